//! Maximum likelihood recovers the hyperparameters that generated the data.

mod common;

use gp::{Dataset, GpModel, Kernel, KernelKind, MeanFunction, MleConfig, NoiseModel, fit_mle};

fn truth() -> GpModel {
    GpModel::new(
        Kernel::new(KernelKind::Matern32, vec![0.7, 1.6], 1.5).unwrap(),
        MeanFunction::linear(vec![0.8, -0.5]),
        NoiseModel::new(0.05).unwrap(),
    )
    .unwrap()
}

fn start() -> GpModel {
    GpModel::new(
        Kernel::isotropic(KernelKind::Matern32, 2, 1.0, 1.0).unwrap(),
        MeanFunction::linear(vec![0.0, 0.0]),
        NoiseModel::new(0.2).unwrap(),
    )
    .unwrap()
}

/// 12 independent data sets of 40 points (480 in all, as a large cluster of
/// episodes would hold, Eq. 46) drawn from `truth()`.
fn data(seed: u64) -> Vec<Dataset> {
    let mut rng = common::rng(seed);
    (0..12)
        .map(|_| common::synthetic(&mut rng, &truth(), 40, 3.0))
        .collect()
}

#[test]
fn mle_recovers_generating_hyperparameters() {
    // Stated tolerances (several standard errors at this data size):
    // length scales and signal variance within a factor 1.35 (|ln ratio| < 0.3),
    // noise variance within 25%, weights within 0.35 absolute.
    for seed in [1, 2] {
        let sets = data(seed);
        let fit = fit_mle(
            &start(),
            &sets,
            &MleConfig {
                seed,
                ..MleConfig::default()
            },
        )
        .unwrap();
        let t = truth();
        let m = &fit.model;
        eprintln!(
            "seed {seed}: {:?} lml {} evals {}",
            m.parameters(),
            fit.log_marginal_likelihood,
            fit.evaluations
        );
        for (got, want) in m.kernel.length_scales.iter().zip(&t.kernel.length_scales) {
            assert!(
                (got / want).ln().abs() < 0.3,
                "seed {seed}: length scale {got} vs {want}"
            );
        }
        let sv = m.kernel.signal_variance / t.kernel.signal_variance;
        assert!(
            sv.ln().abs() < 0.3,
            "seed {seed}: signal variance {}",
            m.kernel.signal_variance
        );
        assert!(
            (m.noise.variance / t.noise.variance - 1.0).abs() < 0.25,
            "seed {seed}: noise {}",
            m.noise.variance
        );
        for (got, want) in m
            .mean
            .weights
            .as_ref()
            .unwrap()
            .iter()
            .zip(t.mean.weights.as_ref().unwrap())
        {
            assert!(
                (got - want).abs() < 0.35,
                "seed {seed}: weight {got} vs {want}"
            );
        }
        // The fit is at least as likely as the truth and as the start.
        let lml = |model: &GpModel| {
            sets.iter()
                .map(|s| model.log_marginal_likelihood(s).unwrap())
                .sum::<f64>()
        };
        assert!(fit.log_marginal_likelihood >= lml(&t) - 1e-6);
        assert!(fit.log_marginal_likelihood >= lml(&start()));
        assert!((fit.log_marginal_likelihood - lml(m)).abs() < 1e-8 * lml(m).abs());
        assert!(fit.starts_completed >= 1);
    }
}

#[test]
fn mle_is_deterministic_respects_bounds_and_rejects_bad_config() {
    let sets = data(3);
    let config = MleConfig {
        length_scale_bounds: (0.9, 1.2),
        restarts: 1,
        seed: 42,
        ..MleConfig::default()
    };
    let a = fit_mle(&start(), &sets[..4], &config).unwrap();
    let b = fit_mle(&start(), &sets[..4], &config).unwrap();
    assert_eq!(a, b);
    for l in &a.model.kernel.length_scales {
        assert!((0.9 - 1e-12..=1.2 + 1e-12).contains(l), "{l}");
    }
    // The true first length scale (0.7) is outside the box: the fit sits on the bound.
    assert!((a.model.kernel.length_scales[0] - 0.9).abs() < 1e-6);
    let bad = MleConfig {
        noise_variance_bounds: (0.0, 1.0),
        ..MleConfig::default()
    };
    assert!(fit_mle(&start(), &sets, &bad).is_err());
    assert!(fit_mle(&start(), &[], &MleConfig::default()).is_err());
}

#[test]
fn mle_with_per_point_noise_scales_recovers_the_noise_variance() {
    // Eq. 43: Sigma = K + sigma_n^2 D with known relative scales D (Eq. 40).
    use rand::Rng;
    let mut rng = common::rng(17);
    let t = truth();
    let sets: Vec<Dataset> = (0..12)
        .map(|_| {
            let x = common::uniform_points(&mut rng, 40, 2, 3.0);
            let scales: Vec<f64> = (0..40).map(|_| rng.random_range(0.3..3.0)).collect();
            let y = common::sample_targets(&mut rng, &t, &x, Some(&scales));
            Dataset::new(x, y)
                .unwrap()
                .with_noise_scale(scales)
                .unwrap()
        })
        .collect();
    let fit = fit_mle(&start(), &sets, &MleConfig::default()).unwrap();
    let ratio = fit.model.noise.variance / t.noise.variance;
    assert!((ratio - 1.0).abs() < 0.25, "noise variance ratio {ratio}");
    for (got, want) in fit
        .model
        .kernel
        .length_scales
        .iter()
        .zip(&t.kernel.length_scales)
    {
        assert!(
            (got / want).ln().abs() < 0.3,
            "length scale {got} vs {want}"
        );
    }
}
