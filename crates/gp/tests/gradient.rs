//! The analytic gradient of the log marginal likelihood against central
//! finite differences, for every kernel and every parameter.

mod common;

use gp::{Dataset, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel};
use rand::Rng;

fn check(model: &GpModel, data: &Dataset) {
    let (lml, grad) = model.log_marginal_likelihood_gradient(data).unwrap();
    let analytic = grad.to_vec();
    let p0 = model.parameters();
    assert_eq!(analytic.len(), p0.len());
    assert!((lml - model.log_marginal_likelihood(data).unwrap()).abs() < 1e-12);
    for k in 0..p0.len() {
        let h = 1e-5;
        let mut m = model.clone();
        let mut p = p0.clone();
        p[k] += h;
        m.set_parameters(&p).unwrap();
        let up = m.log_marginal_likelihood(data).unwrap();
        p[k] -= 2.0 * h;
        m.set_parameters(&p).unwrap();
        let down = m.log_marginal_likelihood(data).unwrap();
        let fd = (up - down) / (2.0 * h);
        let tol = 1e-6 * (1.0 + fd.abs());
        assert!(
            (analytic[k] - fd).abs() < tol,
            "{:?} parameter {k}: analytic {} vs finite difference {fd}",
            model.kernel.kind,
            analytic[k]
        );
    }
}

#[test]
fn gradient_matches_finite_differences_for_every_kernel_and_parameter() {
    let mut rng = common::rng(7);
    for kind in KernelKind::ALL {
        let dim = 3;
        let kernel = Kernel::new(kind, vec![0.8, 1.3, 2.1], 1.7).unwrap();
        let truth = GpModel::new(
            kernel,
            MeanFunction::linear(vec![0.5, -1.0, 0.2]),
            NoiseModel::new(0.1).unwrap(),
        )
        .unwrap();
        let x = common::uniform_points(&mut rng, 15, dim, 2.0);
        let scales: Vec<f64> = (0..15).map(|_| rng.random_range(0.5..2.0)).collect();
        let y = common::sample_targets(&mut rng, &truth, &x, Some(&scales));
        // Evaluate away from the generating parameters so the gradient is not ~0.
        let mut model = truth.clone();
        model.kernel.length_scales = vec![1.1, 0.6, 1.5];
        model.kernel.signal_variance = 0.9;
        model.noise.variance = 0.3;
        model.mean = MeanFunction::linear(vec![0.1, -0.3, 0.6]);
        let plain = Dataset::new(x.clone(), y.clone()).unwrap();
        check(&model, &plain);
        // Eq. 43: per-point noise scales.
        let scaled = plain.with_noise_scale(scales).unwrap();
        check(&model, &scaled);
        // Constant + table mean (no weights): only kernel and noise parameters.
        let mut tab = model.clone();
        tab.mean = MeanFunction {
            constant: 0.3,
            table: Some((0..15).map(|i| (i as f64 * 0.7).sin()).collect()),
            weights: None,
        };
        let indexed = Dataset::new(x, y)
            .unwrap()
            .with_table_index((0..15).collect())
            .unwrap();
        check(&tab, &indexed);
    }
}

#[test]
fn gradient_holds_with_duplicate_inputs_and_small_noise() {
    let mut rng = common::rng(11);
    for kind in KernelKind::ALL {
        let kernel = Kernel::new(kind, vec![0.9, 1.4], 1.2).unwrap();
        let model =
            GpModel::new(kernel, MeanFunction::zero(), NoiseModel::new(1e-3).unwrap()).unwrap();
        let mut x = common::uniform_points(&mut rng, 8, 2, 1.5)
            .as_slice()
            .to_vec();
        x.extend_from_slice(&x.clone()[..4]); // two points repeated
        let x = gp::Points::new(2, x).unwrap();
        let y = common::sample_targets(&mut rng, &model, &x, None);
        check(&model, &Dataset::new(x, y).unwrap());
    }
}
