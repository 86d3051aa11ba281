//! Seeds of the offline stages: every random draw of a stage comes from the
//! run's seed, the stage and the indices of what is drawn, so a stage gives
//! the same result on any thread count and a resumed stage continues exactly.

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of draw `parts` of `stage` in a run seeded by `seed`.
pub fn derive(seed: u64, stage: Stage, parts: &[u64]) -> u64 {
    parts
        .iter()
        .fold(mix(seed ^ mix(stage as u64)), |h, &p| mix(h ^ p))
}

/// The stages that draw random numbers, each its own stream.
#[derive(Clone, Copy, Debug)]
pub enum Stage {
    /// The baseline's perturbed executions.
    Baseline = 1,
    /// The basis environments' friction and torque.
    BasisEnvironments = 2,
    /// The executions in the basis environments.
    Distortions = 3,
    /// The prior environments' friction and torque, and their gait draws.
    PriorEnvironments = 4,
    /// The executions in the prior environments.
    PriorExecutions = 5,
    /// The held-out gaits and their executions.
    HeldOut = 6,
    /// The restarts of the maximum-likelihood fits.
    Fits = 7,
    /// The adaptation experiment's "actual" execution of every gait.
    AdaptationActual = 8,
    /// The adaptation experiment's interactions: their gaits and executions.
    AdaptationInteractions = 9,
    /// The clustering's validation archives (`docs/method.md` item 19).
    ClusteringValidation = 10,
}
