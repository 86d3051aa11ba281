//! GLS weights (Eq. 47) against the closed form built with nalgebra.

mod common;

use gp::{Dataset, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel, gls_weights};
use nalgebra::{DMatrix, DVector};
use rand::Rng;

#[test]
fn gls_weights_equal_the_closed_form_over_several_data_sets() {
    let mut rng = common::rng(21);
    let dim = 4;
    let kernel = Kernel::new(KernelKind::Matern32, vec![0.8, 1.2, 1.5, 0.6], 1.3).unwrap();
    let model = GpModel::new(
        kernel,
        MeanFunction::linear(vec![9.0; dim]),
        NoiseModel::new(0.05).unwrap(),
    )
    .unwrap();
    let mut sets = Vec::new();
    let mut a = DMatrix::<f64>::zeros(dim, dim);
    let mut b = DVector::<f64>::zeros(dim);
    for s in 0..5 {
        let n = 6 + 3 * s;
        let x = common::uniform_points(&mut rng, n, dim, 2.0);
        let y: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let scales: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
        let sigma = DMatrix::from_fn(n, n, |i, j| {
            model.kernel.eval(x.row(i), x.row(j))
                * if i == j { 1.0 + model.jitter.base } else { 1.0 }
                + if i == j {
                    model.noise.variance * scales[i]
                } else {
                    0.0
                }
        });
        let xm = DMatrix::from_fn(n, dim, |i, c| x.row(i)[c]);
        let inv = sigma.try_inverse().unwrap();
        a += xm.transpose() * &inv * &xm;
        b += xm.transpose() * &inv * DVector::from_vec(y.clone());
        sets.push(
            Dataset::new(x, y)
                .unwrap()
                .with_noise_scale(scales)
                .unwrap(),
        );
    }
    let expected = a.lu().solve(&b).unwrap();
    let got = gls_weights(&model, &sets).unwrap();
    for c in 0..dim {
        assert!(
            (got[c] - expected[c]).abs() < 1e-9 * (1.0 + expected[c].abs()),
            "{c}: {} vs {}",
            got[c],
            expected[c]
        );
    }
}

#[test]
fn gls_recovers_exact_linear_weights_and_rejects_degenerate_features() {
    let mut rng = common::rng(22);
    let w = [1.5, -0.7];
    let kernel = Kernel::isotropic(KernelKind::Rbf, 2, 1.0, 1.0).unwrap();
    let model = GpModel::new(kernel, MeanFunction::zero(), NoiseModel::new(1e-3).unwrap()).unwrap();
    let x = common::uniform_points(&mut rng, 30, 2, 3.0);
    let y: Vec<f64> = (0..30)
        .map(|i| w[0] * x.row(i)[0] + w[1] * x.row(i)[1])
        .collect();
    let got = gls_weights(&model, &[Dataset::new(x, y).unwrap()]).unwrap();
    assert!(
        (got[0] - w[0]).abs() < 1e-8 && (got[1] - w[1]).abs() < 1e-8,
        "{got:?}"
    );
    // All features zero: the normal matrix is singular -> error, not NaN.
    let zero = gp::Points::new(2, vec![0.0; 6]).unwrap();
    assert!(gls_weights(&model, &[Dataset::new(zero, vec![1.0, 2.0, 3.0]).unwrap()]).is_err());
    assert!(gls_weights(&model, &[]).is_err());
}
