//! Bad input is an error, never a NaN; plain data round-trips through serde
//! and is validated on the way in.

use gp::{Dataset, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel};

#[test]
fn bad_inputs_are_errors_not_nan() {
    use gp::{GpError, Points};
    assert!(matches!(
        Points::new(2, vec![0.0, f64::NAN]),
        Err(GpError::NonFinite { .. })
    ));
    assert!(matches!(
        Points::new(2, vec![0.0, 1.0, 2.0]),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(Points::new(0, vec![]).is_err());
    assert!(Points::from_rows(&[vec![0.0, 1.0], vec![2.0]]).is_err());
    let x = Points::new(1, vec![0.0, 1.0]).unwrap();
    assert!(matches!(
        Dataset::new(x.clone(), vec![1.0, f64::INFINITY]),
        Err(GpError::NonFinite { .. })
    ));
    assert!(Dataset::new(x.clone(), vec![1.0]).is_err());
    assert!(
        Dataset::new(x.clone(), vec![1.0, 2.0])
            .unwrap()
            .with_noise_scale(vec![1.0, 0.0])
            .is_err()
    );
    let data = Dataset::new(x, vec![1.0, 2.0]).unwrap();
    let mut model = GpModel::new(
        Kernel::isotropic(KernelKind::Rbf, 1, 1.0, 1.0).unwrap(),
        MeanFunction::zero(),
        NoiseModel::new(0.1).unwrap(),
    )
    .unwrap();
    model.kernel.length_scales[0] = f64::NAN;
    assert!(matches!(
        model.log_marginal_likelihood(&data),
        Err(GpError::NonFinite { .. })
    ));
    model.kernel.length_scales[0] = 1.0;
    model.noise.variance = -1.0;
    assert!(model.log_marginal_likelihood(&data).is_err());
    model.noise.variance = 0.1;
    // Wrong input dimension for the kernel; a table mean without indices.
    let wide = Dataset::new(Points::new(2, vec![0.0; 4]).unwrap(), vec![1.0, 2.0]).unwrap();
    assert!(matches!(
        model.log_marginal_likelihood(&wide),
        Err(GpError::DimensionMismatch { .. })
    ));
    model.mean = MeanFunction::table(vec![0.0, 0.0]);
    assert_eq!(
        model.log_marginal_likelihood(&data),
        Err(GpError::MissingTableIndex)
    );
    assert!(model.set_parameters(&[0.0, f64::NAN, 0.0]).is_err());
}

#[test]
fn plain_data_round_trips_and_deserialisation_validates() {
    use gp::{MleConfig, OnlineConfig, Points};
    let model = GpModel::new(
        Kernel::new(KernelKind::Matern12, vec![1.0, 2.0], 4.0).unwrap(),
        MeanFunction::table(vec![0.5, 1.5]),
        NoiseModel::new(0.01).unwrap(),
    )
    .unwrap();
    let bytes = postcard::to_allocvec(&model).unwrap();
    assert_eq!(postcard::from_bytes::<GpModel>(&bytes).unwrap(), model);
    let config = OnlineConfig::from_model(&model, 8);
    let bytes = postcard::to_allocvec(&config).unwrap();
    assert_eq!(
        postcard::from_bytes::<OnlineConfig>(&bytes).unwrap(),
        config
    );
    let mle = MleConfig::default();
    assert_eq!(
        postcard::from_bytes::<MleConfig>(&postcard::to_allocvec(&mle).unwrap()).unwrap(),
        mle
    );
    let data = Dataset::new(
        Points::new(2, vec![0.0, 1.0, 2.0, 3.0]).unwrap(),
        vec![1.0, 2.0],
    )
    .unwrap()
    .with_table_index(vec![0, 1])
    .unwrap();
    let bytes = postcard::to_allocvec(&data).unwrap();
    assert_eq!(postcard::from_bytes::<Dataset>(&bytes).unwrap(), data);
    // A NaN smuggled into serialised points is rejected on the way in.
    #[derive(serde::Serialize)]
    struct Raw {
        dim: usize,
        data: Vec<f64>,
    }
    let bad = postcard::to_allocvec(&Raw {
        dim: 1,
        data: vec![f64::NAN],
    })
    .unwrap();
    assert!(postcard::from_bytes::<Points>(&bad).is_err());
}
