//! The archive side's offline pipeline (Sec. IV-A to IV-D, V-B to V-D): from
//! a MAP-Elites repertoire to the input space of every model and the prior
//! of the Dirichlet-process mixture.
//!
//! 1. [`baseline`]: each gait's deployment baseline, the mean of K perturbed
//!    executions in the default environment.
//! 2. [`distortions`]: every gait in the basis environments (5 damage states
//!    x random friction and torque).
//! 3. [`basis`]: the SVD basis per output (Eq. 23-25), refined for arc by
//!    gradient descent (Eq. 55), its size at the elbow, the error filter and
//!    the basis recomputed on the kept gaits; [`pca`]: the gaits'
//!    coordinates X_d (Eq. 28-30).
//! 4. [`priors`]: GP parameters fitted by maximum likelihood in random
//!    environments (Eq. 41-43); [`heldout`]: how well they predict.
//! 5. [`table1`]: the paper's clustering data set (Table I), labelled
//!    episodes for the archive.
//! 6. [`chain`]: the stages as one resumable chain with a directory of
//!    artifacts, each recording the ids of its inputs; [`figures`]: Fig. 8-11.
//!
//! It runs the simulator (through the robot crate) and the GP numerics; it
//! must not know about processes, IPC, the maze or the online learners. Its
//! artifacts' types live in `dynamics`, which every consumer reads.

pub mod baseline;
pub mod basis;
pub mod calibration;
pub mod chain;
pub mod cli;
pub mod distortions;
pub mod environments;
mod error;
pub mod execution;
pub mod figures;
pub mod heldout;
pub mod pca;
pub mod priors;
pub mod seeds;
pub mod table1;

pub use chain::{OfflineSettings, OfflineSummary, Preset, StagePaths};
pub use error::{OfflineError, Result};
