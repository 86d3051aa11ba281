//! The noise calibration (`offline::calibration`) on synthetic prior
//! samples whose answer is known: four environments of distinct damage,
//! two samples each, each sample's weights its environment's with a small
//! error (as a fit to few interactions has) and its noise understated 8
//! times. The calibration must find the 8: below it one half's episodes,
//! clustered over the other half, split their environments; from it on
//! they do not. The same samples with their true noise must get 1.
//! Synthetic data: no physics, so it is fast.

mod common;

use dynamics::{
    ArcParams, Baseline, DistortionBasis, EnvironmentLabel, GpParams, NoiseEpsilons,
    PriorInteraction, PriorSample, Representation,
};
use offline::calibration::{FACTORS, calibrate, pair_score};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const GAITS: usize = 120;
const DIMS: usize = 2;
/// The observation noise of every interaction, metres.
const NOISE: f64 = 0.03;
/// How far apart the environments' distortions are (of the weights
/// below): near enough that a sample's small error matters.
const SCALE: f64 = 0.15;
/// The spread of a sample's weights about its environment's.
const SPREAD: f64 = 0.05;
/// How many times every sample understates the noise.
const UNDERSTATED: f64 = 8.0;

fn basis(rows: &[Vec<f64>]) -> DistortionBasis {
    common::synthetic_basis(rows, DIMS)
}

/// Each environment's linear distortion of dx and dy (Eq. 21).
const WEIGHTS: [[[f64; DIMS]; 2]; 4] = [
    [[0.0, 0.0], [0.0, 0.0]],
    [[0.6, -0.3], [0.2, 0.5]],
    [[-0.5, 0.4], [0.6, -0.2]],
    [[0.3, 0.7], [-0.6, -0.4]],
];

struct Prior {
    basis: DistortionBasis,
    baselines: Vec<Baseline>,
    samples: Vec<PriorSample>,
}

fn prior() -> Prior {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let rows: Vec<Vec<f64>> = (0..GAITS)
        .map(|_| (0..DIMS).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let baselines: Vec<Baseline> = (0..GAITS)
        .map(|i| {
            let arc = ArcParams::new(0.3 + 0.002 * i as f64, 0.05, -3.0 + 0.05 * i as f64);
            Baseline::single(arc.endpoint(), arc, 0.0)
        })
        .collect();
    let mut samples = Vec::new();
    // Samples 2e and 2e + 1 are environment e's: each half has all four.
    for k in 0..8 {
        let e = k / 2;
        let interactions: Vec<PriorInteraction> = (0..39)
            .map(|_| {
                let g = rng.random_range(0..GAITS);
                let b = baselines[g];
                let d = |o: usize| -> f64 {
                    rows[g]
                        .iter()
                        .zip(WEIGHTS[e][o])
                        .map(|(x, w)| x * w * SCALE)
                        .sum()
                };
                let mut n = || NOISE * rng.sample::<f64, _>(StandardNormal);
                PriorInteraction {
                    gait: g as u32,
                    displacement: [
                        b.displacement[0] + d(0) + n(),
                        b.displacement[1] + d(1) + n(),
                    ],
                    arc: b.arc,
                }
            })
            .collect();
        // A fitted sample's weights miss its environment's a little, and
        // its noise is understated (fitted to its own few interactions).
        let mut params = |o: usize| GpParams {
            weights: WEIGHTS[e][o]
                .iter()
                .map(|w| w * SCALE + SPREAD * rng.sample::<f64, _>(StandardNormal))
                .collect(),
            length_scales: vec![1.0; DIMS],
            signal_variance: 1e-4,
            noise_variance: NOISE * NOISE / UNDERSTATED,
        };
        samples.push(PriorSample {
            environment: EnvironmentLabel {
                damaged_leg: (e > 0).then_some(e as u8),
                friction: 0.9,
                torque_scale: 0.9,
            },
            interactions,
            displacement: vec![params(0), params(1)],
            arc: Vec::new(),
            log_likelihood: Vec::new(),
        });
    }
    Prior {
        basis: basis(&rows),
        baselines,
        samples,
    }
}

fn calibrated(p: &Prior, samples: &[PriorSample]) -> offline::calibration::Calibration {
    calibrate(
        &p.basis,
        &p.baselines,
        samples,
        Representation::Displacement,
        &NoiseEpsilons::default(),
        3,
        2,
    )
    .unwrap()
}

#[test]
fn noise_understated_eight_times_gets_a_factor_of_eight_and_true_noise_one() {
    let p = prior();
    let understated = calibrated(&p, &p.samples);
    assert_eq!(
        understated.factor, UNDERSTATED,
        "scores {:?}",
        understated.scores
    );
    // Below the right factor environments split; from it on they do not.
    for (f, s) in FACTORS.iter().zip(&understated.scores) {
        assert_eq!(*s == 1.0, *f >= UNDERSTATED, "x{f}: {s}");
    }
    let mut honest = p.samples.clone();
    offline::calibration::apply(&mut honest, Representation::Displacement, UNDERSTATED);
    let restored = calibrated(&p, &honest);
    assert_eq!(restored.factor, 1.0, "scores {:?}", restored.scores);
    // Only the product of noise and factor enters the clustering: the same
    // scores at the same products.
    for (k, f) in FACTORS.iter().enumerate() {
        if let Some(j) = FACTORS.iter().position(|g| *g == f * UNDERSTATED) {
            assert_eq!(restored.scores[k], understated.scores[j], "x{f}");
        }
    }
}

#[test]
fn the_pair_score_counts_environments_together_and_damages_apart() {
    // Two environments of one damage (0, 1) and one of another (2).
    let damage = [0, 0, 0, 0, 1, 1];
    let environment = [0, 0, 1, 1, 2, 2];
    assert_eq!(pair_score(&damage, &environment, &[0, 0, 1, 1, 2, 2]), 1.0);
    // Merging the same-damage environments costs nothing.
    assert_eq!(pair_score(&damage, &environment, &[0, 0, 0, 0, 2, 2]), 1.0);
    // Merging everything keeps pairs together but no damage apart.
    assert_eq!(pair_score(&damage, &environment, &[0; 6]), 0.5);
    // Every episode alone: no environment together, every damage apart.
    assert_eq!(pair_score(&damage, &environment, &[0, 1, 2, 3, 4, 5]), 0.5);
}
