//! Why an offline stage failed.

use thiserror::Error;

/// Why an offline stage failed; every variant says what was being done.
#[derive(Debug, Error)]
pub enum OfflineError {
    /// An execution failed (diverged or refused its input).
    #[error("gait {gait} in {environment}: {source}")]
    Execution {
        /// The gait, an index into the repertoire being evaluated.
        gait: usize,
        /// Where.
        environment: String,
        /// Why.
        source: robot::SimError,
    },
    /// The arc fit of an execution failed.
    #[error("gait {gait}: arc fit: {source}")]
    ArcFit {
        /// The gait.
        gait: usize,
        /// Why.
        source: dynamics::ArcFitError,
    },
    /// Reading or writing an artifact failed.
    #[error(transparent)]
    Artifact(#[from] dynamics::ArtifactError),
    /// The repertoire is not usable.
    #[error(transparent)]
    Repertoire(#[from] dynamics::RepertoireError),
    /// A Gaussian-process computation failed.
    #[error("{what}: {source}")]
    Gp {
        /// What was being computed.
        what: String,
        /// Why.
        source: gp::GpError,
    },
    /// A mixture computation (data sets, likelihoods, clustering) failed.
    #[error(transparent)]
    Dpmm(#[from] dpmm::DpmmError),
    /// An input artifact does not belong with the others, or a setting is
    /// out of range.
    #[error("{0}")]
    Invalid(String),
}

/// Shorthand.
pub type Result<T> = std::result::Result<T, OfflineError>;
