//! The Dirichlet-process mixture of Gaussian processes over episodes
//! (Sec. II-C, IV-D and IV-E).
//!
//! - [`observation`]: what the models see of an interaction (a gait's
//!   distortion at its coordinates) and the GP of one output given its
//!   parameters: one definition for the prior fits, the clustering and the
//!   online mixture.
//! - [`likelihood`]: every episode's log likelihood under every prior sample
//!   (Eq. 42), and the sufficient statistics of an episode under one kernel
//!   that make Eq. 46-47 cheap.
//! - [`stats`]: every episode's GLS statistics under the samples the large
//!   clusters use, packed, so a large cluster's model is a sum that an
//!   episode joining or leaving updates (Eq. 46-47 at any archive size).
//! - [`gibbs`]: the collapsed Gibbs sampler over episodes with the CRP prior
//!   (Eq. 9, 13-16, 44-47), seeded and sequential (deterministic on any
//!   thread count; only the precomputation is parallel), its sweeps over
//!   every episode or, incrementally, the new ones and a bounded set of
//!   old ones.
//! - [`system`]: the adaptation system of a configuration (Eq. 51).
//! - [`metrics`]: the adjusted Rand index and the misclassified count.
//!
//! It knows nothing of processes, files, the archive's store or physics.

pub mod gibbs;
pub mod likelihood;
pub mod metrics;
pub mod observation;
pub mod stats;
pub mod system;

pub use gibbs::{Clustering, GibbsConfig, GibbsRun, Visits};
pub use likelihood::LikelihoodTable;
pub use observation::{OUTPUTS, Observed, outputs_of};

/// Why a mixture computation failed.
#[derive(Debug, thiserror::Error)]
pub enum DpmmError {
    /// A Gaussian-process computation failed.
    #[error("{what}: {source}")]
    Gp {
        /// What was being computed.
        what: String,
        /// Why.
        source: gp::GpError,
    },
    /// Inputs that do not belong together.
    #[error("{0}")]
    Invalid(String),
    /// The run was cancelled before its first sweep ended.
    #[error("cancelled")]
    Cancelled,
}

/// Shorthand.
pub type Result<T> = std::result::Result<T, DpmmError>;

pub(crate) fn gp_error(what: impl Into<String>) -> impl FnOnce(gp::GpError) -> DpmmError {
    let what = what.into();
    move |source| DpmmError::Gp { what, source }
}
