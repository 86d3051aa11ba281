//! The Ant robot simulated in rapier3d: its body, its periodic controller,
//! the environments that distort it, and the execution of one gait.
//!
//! This is the robot itself, shared by the simulator process (`sim-proc`),
//! the offline commands (MAP-Elites, the basis, the priors) and the
//! supervisor's in-process experiments. It knows the robot and the physics
//! and must not know GPs, clustering, the maze or IPC: results leave it as
//! plain data ([`Execution`]) in the start frame of the robot.
//!
//! # Motor calibration
//!
//! The paper's PD gains and its +-1 clamp are PyBullet action units; PyBullet's
//! Ant turns one unit into 250 N m. Here the PD of Eq. 54 is rapier's implicit
//! joint motor with stiffness `Kp T`, damping `Kd T` and force limit `T`, where
//! `T` = [`simulation::TORQUE_PER_ACTION`] x the environment's torque scale.
//! See `README.md` beside this crate for the figures that calibrate it.

pub mod ant;
pub mod controller;
pub mod environment;
pub mod execute;
pub mod jointed;
pub mod simulation;

pub use controller::{GENE_COUNT, Genes, PeriodicController};
pub use environment::{Damage, Environment};
pub use execute::{Execution, ExecutionConfig, execute, execute_with};
/// How the multibody's mass matrices are built (the vendored rapier's patch).
pub use rapier3d::prelude::MultibodyAlgorithm;
pub use simulation::{
    AntSimulation, BodyModel, MULTIBODY_ALGORITHM_NAMES, MotorCalibration, PHYSICS_FINGERPRINT,
    SolverSettings, multibody_algorithm_named,
};

/// What can go wrong when asking for a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A gene is missing, not finite or outside [0, 1].
    #[error("invalid genes: {0}")]
    InvalidGenes(String),
    /// An environment value is out of range.
    #[error("invalid environment: {0}")]
    InvalidEnvironment(String),
    /// The execution settings make no sense.
    #[error("invalid execution settings: {0}")]
    InvalidConfig(String),
    /// The physics produced a non-finite state.
    #[error("the simulation diverged at step {step}")]
    Diverged {
        /// The step at which a non-finite value was seen.
        step: usize,
    },
}

/// Uniformly random genes in [0, 1] from `seed` (ChaCha8: the same on every machine).
pub fn random_genes(seed: u64) -> Genes {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut values = [0.0; GENE_COUNT];
    values.iter_mut().for_each(|g| *g = rng.random::<f64>());
    Genes::new(values).expect("uniform [0, 1) samples are valid genes")
}
