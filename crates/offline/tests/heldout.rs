//! The prior-sample GPs predict held-out gaits because of the basis: with
//! the true coordinates they beat the bare baseline by far, with noise in
//! place of the basis they do not (issue 12's "fails when the basis is
//! replaced by noise"). Synthetic data: no physics, so it is fast.

mod common;

use dynamics::{
    ArcParams, Baseline, DistortionBasis, EnvironmentLabel, NoiseEpsilons, PriorInteraction,
};
use offline::heldout::{predict_endpoints, rmse};
use offline::priors::fit_sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const GAITS: usize = 200;
const DIMS: usize = 3;

fn basis(rows: &[Vec<f64>]) -> DistortionBasis {
    common::synthetic_basis(rows, DIMS)
}

#[test]
fn the_basis_not_noise_is_what_predicts_held_out_gaits() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut normal = || rng.sample::<f64, _>(StandardNormal);
    let truth: Vec<Vec<f64>> = (0..GAITS)
        .map(|_| (0..DIMS).map(|_| normal()).collect())
        .collect();
    let noise: Vec<Vec<f64>> = (0..GAITS)
        .map(|_| (0..DIMS).map(|_| normal()).collect())
        .collect();
    let baselines: Vec<Baseline> = (0..GAITS)
        .map(|i| {
            let arc = ArcParams::new(0.3 + 0.001 * i as f64, 0.05, -3.0 + 0.03 * i as f64);
            Baseline::single(arc.endpoint(), arc, 0.0)
        })
        .collect();
    // The environment's distortion of each output is linear in the true
    // coordinates (Eq. 21), plus a little observation noise.
    let weights = [
        [0.8, -0.5, 0.3],
        [-0.4, 0.6, 0.5],
        [0.05, 0.02, -0.03],
        [0.02, -0.01, 0.02],
        [0.1, 0.05, -0.08],
    ];
    let distortion =
        |i: usize, d: usize| -> f64 { truth[i].iter().zip(&weights[d]).map(|(x, w)| x * w).sum() };
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let observe = |i: usize, rng: &mut ChaCha8Rng| {
        let b = baselines[i];
        let mut n = || 0.02 * rng.sample::<f64, _>(StandardNormal);
        PriorInteraction {
            gait: i as u32,
            displacement: [
                b.displacement[0] + distortion(i, 0) + n(),
                b.displacement[1] + distortion(i, 1) + n(),
            ],
            arc: ArcParams::new(
                b.arc.v + distortion(i, 2) + 0.1 * n(),
                b.arc.omega + distortion(i, 3) + 0.1 * n(),
                b.arc.phi + distortion(i, 4) + 0.1 * n(),
            ),
        }
    };
    let train: Vec<PriorInteraction> = (0..64).map(|k| observe(3 * k, &mut rng)).collect();
    let test: Vec<usize> = (0..64).map(|k| 3 * k + 1).collect();
    let actual: Vec<[f64; 2]> = test
        .iter()
        .map(|&i| {
            let b = baselines[i].displacement;
            [b[0] + distortion(i, 0), b[1] + distortion(i, 1)]
        })
        .collect();
    let bare: Vec<[f64; 2]> = test.iter().map(|&i| baselines[i].displacement).collect();
    let env = EnvironmentLabel {
        damaged_leg: None,
        friction: 0.8,
        torque_scale: 0.8,
    };
    let eps = NoiseEpsilons::default();
    let errors = |rows: &[Vec<f64>]| {
        let basis = basis(rows);
        let sample = fit_sample(&basis, &baselines, env, train.clone(), &eps, 7).unwrap();
        let (xy, _) = predict_endpoints(&basis, &baselines, &sample, &train, &test, &eps).unwrap();
        rmse(&xy, &actual)
    };
    let (with_basis, with_noise, baseline) = (errors(&truth), errors(&noise), rmse(&bare, &actual));
    assert!(
        with_basis < 0.3 * baseline && with_basis < 0.5 * with_noise,
        "RMSE with the basis {with_basis:.3}, with noise {with_noise:.3}, bare baseline {baseline:.3}"
    );
}
