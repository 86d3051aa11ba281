//! Online conditioning equals batch conditioning (to 1e-9), and the online
//! model's failure modes are errors that leave it unchanged.

mod common;

use gp::{
    Dataset, GpError, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig,
    OnlineGp, Points,
};
use rand::Rng;

const TOL: f64 = 1e-9;

fn close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() < TOL * (1.0 + y.abs()),
            "{what}[{i}]: online {x} vs batch {y}"
        );
    }
}

#[test]
fn online_equals_batch_for_every_kernel_with_repeats_and_arbitrary_points() {
    let mut rng = common::rng(3);
    for kind in KernelKind::ALL {
        let dim = 5;
        let candidates = common::uniform_points(&mut rng, 60, dim, 2.0);
        let kernel = Kernel::new(kind, vec![0.7, 1.0, 1.3, 2.0, 0.9], 1.4).unwrap();
        let model = GpModel::new(
            kernel,
            MeanFunction::linear(vec![0.3, -0.2, 0.1, 0.0, 0.5]),
            NoiseModel::new(0.02).unwrap(),
        )
        .unwrap();
        let mut online =
            OnlineGp::new(OnlineConfig::from_model(&model, 40), candidates.clone()).unwrap();
        let mut rows: Vec<f64> = Vec::new();
        let mut ys = Vec::new();
        for step in 0..30 {
            let y: f64 = rng.random_range(-2.0..2.0);
            if step % 7 == 6 {
                let p: Vec<f64> = (0..dim).map(|_| rng.random_range(-2.0..2.0)).collect();
                online.observe_point(&p, &[y], 1.0).unwrap();
                rows.extend_from_slice(&p);
            } else {
                // Small index range: many repeated gaits (duplicate inputs).
                let c = rng.random_range(0..12);
                online.observe(c, &[y]).unwrap();
                rows.extend_from_slice(candidates.row(c));
            }
            ys.push(y);
            if step % 5 == 4 || step == 29 {
                let data =
                    Dataset::new(Points::new(dim, rows.clone()).unwrap(), ys.clone()).unwrap();
                let post = model.condition(&data).unwrap();
                assert_eq!(post.jitter(), 0.0);
                let pred = post.predict(&candidates, None).unwrap();
                close(online.mean(0).unwrap(), &pred.mean, "mean");
                close(online.variance(), &pred.variance, "variance");
                let lml = model.log_marginal_likelihood(&data).unwrap();
                assert!(
                    (online.log_marginal_likelihood(0).unwrap() - lml).abs()
                        < TOL * (1.0 + lml.abs()),
                    "{kind:?} lml"
                );
            }
        }
    }
}

#[test]
fn shared_kernel_outputs_with_table_mean_and_noise_scales_equal_batch() {
    // The RTE shape: 2-D inputs, per-candidate table means, two outputs, Matern 1/2 variance 4.
    let mut rng = common::rng(5);
    let p = 80;
    let candidates = common::uniform_points(&mut rng, p, 2, 4.8);
    let tables: Vec<Vec<f64>> = (0..2)
        .map(|o| (0..p).map(|c| candidates.row(c)[o]).collect())
        .collect();
    let scales: Vec<f64> = (0..p).map(|_| rng.random_range(0.5..3.0)).collect();
    let kernel = Kernel::isotropic(KernelKind::Matern12, 2, 1.0, 4.0).unwrap();
    let noise = NoiseModel::new(0.01).unwrap();
    let mut config = OnlineConfig::shared(
        kernel.clone(),
        noise,
        tables.iter().cloned().map(MeanFunction::table).collect(),
        25,
    );
    config.candidate_noise_scale = Some(scales.clone());
    let mut online = OnlineGp::new(config, candidates.clone()).unwrap();
    let mut idx = Vec::new();
    let mut ys = [Vec::new(), Vec::new()];
    for _ in 0..25 {
        let c = rng.random_range(0..p);
        let y = [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)];
        online.observe(c, &y).unwrap();
        idx.push(c);
        ys[0].push(y[0]);
        ys[1].push(y[1]);
    }
    assert_eq!(
        online.observe(0, &[0.0, 0.0]),
        Err(GpError::CapacityExceeded { capacity: 25 })
    );
    // Undo the last three, redo them: back to the same state.
    let full = (
        online.mean(1).unwrap().to_vec(),
        online.variance().to_vec(),
        online.total_log_marginal_likelihood(),
    );
    online.truncate(22);
    assert_eq!(online.len(), 22);
    for k in 22..25 {
        online.observe(idx[k], &[ys[0][k], ys[1][k]]).unwrap();
    }
    close(online.mean(1).unwrap(), &full.0, "mean after truncate");
    close(online.variance(), &full.1, "variance after truncate");
    assert!((online.total_log_marginal_likelihood() - full.2).abs() < TOL * (1.0 + full.2.abs()));
    let x = candidates.select(&idx).unwrap();
    let all: Vec<usize> = (0..p).collect();
    let mut total = 0.0;
    for o in 0..2 {
        let model = GpModel::new(
            kernel.clone(),
            MeanFunction::table(tables[o].clone()),
            noise,
        )
        .unwrap();
        let data = Dataset::new(x.clone(), ys[o].clone())
            .unwrap()
            .with_table_index(idx.clone())
            .unwrap()
            .with_noise_scale(idx.iter().map(|&c| scales[c]).collect())
            .unwrap();
        let pred = model
            .condition(&data)
            .unwrap()
            .predict(&candidates, Some(&all))
            .unwrap();
        close(online.mean(o).unwrap(), &pred.mean, "mean");
        close(online.variance(), &pred.variance, "variance");
        let lml = model.log_marginal_likelihood(&data).unwrap();
        assert!((online.log_marginal_likelihood(o).unwrap() - lml).abs() < TOL * (1.0 + lml.abs()));
        total += lml;
    }
    assert!((online.total_log_marginal_likelihood() - total).abs() < TOL * (1.0 + total.abs()));
}

#[test]
fn failures_are_errors_and_leave_the_model_unchanged() {
    let mut rng = common::rng(9);
    let candidates = common::uniform_points(&mut rng, 10, 2, 1.0);
    let kernel = Kernel::isotropic(KernelKind::Rbf, 2, 1.0, 1.0).unwrap();
    let table = MeanFunction::table(vec![0.5; 10]);
    let mut gp = OnlineGp::new(
        OnlineConfig::shared(kernel, NoiseModel::new(0.1).unwrap(), vec![table], 4),
        candidates,
    )
    .unwrap();
    gp.observe(1, &[1.0]).unwrap();
    let before = (
        gp.mean(0).unwrap().to_vec(),
        gp.variance().to_vec(),
        gp.log_marginal_likelihood(0).unwrap(),
    );
    assert!(matches!(
        gp.observe(1, &[f64::NAN]),
        Err(GpError::NonFinite { .. })
    ));
    assert!(matches!(
        gp.observe(10, &[1.0]),
        Err(GpError::IndexOutOfRange { .. })
    ));
    assert!(matches!(
        gp.observe(1, &[1.0, 2.0]),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert_eq!(
        gp.observe_point(&[0.0, 0.0], &[1.0], 1.0),
        Err(GpError::MissingTableIndex)
    );
    assert!(matches!(
        gp.observe_point(&[f64::NAN, 0.0], &[1.0], 1.0),
        Err(GpError::NonFinite { .. })
    ));
    assert_eq!(gp.len(), 1);
    assert_eq!(
        before,
        (
            gp.mean(0).unwrap().to_vec(),
            gp.variance().to_vec(),
            gp.log_marginal_likelihood(0).unwrap()
        )
    );
    gp.reset();
    assert!(gp.is_empty());
    assert_eq!(gp.mean(0).unwrap(), &[0.5; 10]);
    assert!(matches!(gp.mean(1), Err(GpError::IndexOutOfRange { .. })));
    assert!(gp.log_marginal_likelihood(1).is_err());
    assert_eq!(gp.variance(), &[1.0; 10]);
    assert!(
        OnlineGp::new(
            OnlineConfig::from_model(
                &GpModel::new(
                    Kernel::isotropic(KernelKind::Rbf, 3, 1.0, 1.0).unwrap(),
                    MeanFunction::zero(),
                    NoiseModel::new(0.1).unwrap()
                )
                .unwrap(),
                3
            ),
            gp.candidates().clone()
        )
        .is_err()
    );
}

#[test]
fn repeated_observations_with_near_zero_noise_stay_finite() {
    // The same gait observed 20 times with noise 1e-12: the base jitter keeps
    // every pivot positive; the posterior at that gait collapses to the mean
    // of the observations.
    let candidates = Points::from_rows(&[[0.0, 0.0], [1.0, 0.5], [3.0, 3.0]]).unwrap();
    let kernel = Kernel::isotropic(KernelKind::Matern32, 2, 1.0, 2.0).unwrap();
    let model = GpModel::new(
        kernel,
        MeanFunction::zero(),
        NoiseModel::new(1e-12).unwrap(),
    )
    .unwrap();
    let mut gp = OnlineGp::new(OnlineConfig::from_model(&model, 20), candidates).unwrap();
    for i in 0..20 {
        gp.observe(1, &[1.0 + if i % 2 == 0 { 1e-7 } else { -1e-7 }])
            .unwrap();
    }

    assert!(
        gp.mean(0)
            .unwrap()
            .iter()
            .chain(gp.variance())
            .all(|v| v.is_finite())
    );
    assert!((gp.mean(0).unwrap()[1] - 1.0).abs() < 1e-5);
    assert!(gp.variance()[1] < 1e-6);
    assert!(gp.log_marginal_likelihood(0).unwrap().is_finite());
}
