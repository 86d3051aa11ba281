//! The simulated environments of the offline pipeline (Sec. V-C, V-D).

use dynamics::EnvironmentLabel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot::environment::{Damage, Environment};

use crate::seeds::{Stage, derive};

/// Friction and torque scale of the random environments are drawn from
/// U(0.7, 1) (Sec. V-C: "randomly selected from a uniformly distribution
/// between 0.7 to 1"; Sec. V-D the same).
pub const RANDOM_RANGE: [f64; 2] = [0.7, 1.0];

/// The basis environments: for each of the five damage states (intact, legs
/// 1-4) `per_damage` environments with random friction and torque (the
/// paper: 6, so 30 in all).
pub fn basis_environments(per_damage: usize, seed: u64) -> Vec<EnvironmentLabel> {
    let mut rng = ChaCha8Rng::seed_from_u64(derive(seed, Stage::BasisEnvironments, &[]));
    Damage::ALL
        .iter()
        .flat_map(|damage| std::iter::repeat_n(*damage, per_damage))
        .map(|damage| random_label(damage, &mut rng))
        .collect()
}

/// The prior environments: environment `i` has damage state `i mod 5`
/// (evenly over the five, Sec. V-D) and random friction and torque.
pub fn prior_environments(count: usize, seed: u64) -> Vec<EnvironmentLabel> {
    let mut rng = ChaCha8Rng::seed_from_u64(derive(seed, Stage::PriorEnvironments, &[]));
    (0..count)
        .map(|i| random_label(Damage::ALL[i % Damage::ALL.len()], &mut rng))
        .collect()
}

fn random_label(damage: Damage, rng: &mut ChaCha8Rng) -> EnvironmentLabel {
    let [lo, hi] = RANDOM_RANGE;
    EnvironmentLabel {
        damaged_leg: damage.leg_index().map(|i| i as u8 + 1),
        friction: rng.random_range(lo..hi),
        torque_scale: rng.random_range(lo..hi),
    }
}

/// The simulated environment of `label`, with the deployment's
/// perturbation (every offline execution is a deployment-like one).
pub fn simulated(label: &EnvironmentLabel) -> Environment {
    Environment::of_label(label)
}
