//! The shared domain model of colearn: everything the offline pipeline and the
//! online processes must agree on about a robot's gaits and how they move it.
//!
//! - [`trajectory`]: the trajectory samples of one execution.
//! - [`arc`] and [`arc_fit`]: the arc-based dynamics representation (Sec. IV-C):
//!   (v, omega, phi), the endpoint map (Eq. 37), relative noises (Eq. 40) and the
//!   bounded circle fit (Eq. 32-35).
//! - [`representation`]: displacement- and arc-based outcomes and distortions
//!   (outcome minus baseline, Sec. V-C).
//! - [`repertoire`]: gaits and the MAP-Elites repertoire (Sec. V-B);
//!   [`summary`]: its summary and CSV export.
//! - [`episode`]: the episodes robots upload to the archive (Sec. IV-D).
//! - [`artifact`]: the versioned, checksummed file format of every artifact
//!   the project writes.
//! - [`baseline`]: a gait's deployment baseline (the mean of perturbed
//!   executions in the default environment);
//! - [`environment`], [`distortion_data`], [`basis`] and [`priors`]: the
//!   offline pipeline's artifacts (Sec. IV-A to IV-D, V-C/D): outcomes in the
//!   basis environments, the distortion basis with each gait's coordinates,
//!   and the Monte Carlo prior samples of GP parameters; [`adaptation`]: the
//!   adaptation system the clustering hands the robots.
//! - [`stats`]: the descriptive statistics the benches and tests share
//!   ([`stats::median`]).
//!
//! This crate must know nothing of the physics engine (rapier), of IPC
//! (iceoryx2) or of processes: it is plain data and numerics, used by the
//! simulator, the learner, the planner and the archive alike. Equation and
//! section numbers refer to the paper, "Collaborative Learning with Dirichlet
//! Process Clustering for Rapid Online Adaptation in Robotics".

pub mod adaptation;
pub mod arc;
pub mod arc_fit;
pub mod artifact;
pub mod baseline;
pub mod basis;
pub mod distortion_data;
pub mod environment;
pub mod episode;
pub mod layout;
pub mod priors;
pub mod repertoire;
pub mod representation;
pub mod scenario;
pub mod stats;
pub mod summary;
pub mod table1;
pub mod trajectory;

pub use adaptation::{AdaptationSystem, ClusterModel, InputsMismatch, SystemInputs};
pub use arc::{ArcParams, ArcRelativeNoise, EXECUTION_DURATION, NoiseEpsilons, wrap_angle};
pub use arc_fit::{ArcFit, ArcFitError, ArcFitResult, ArcShape, fit_arc, kasa_centre};
pub use artifact::{Artifact, ArtifactError, ArtifactHeader, ArtifactKind, content_id};
pub use baseline::{
    BASELINE_EVALUATIONS, Baseline, SPREAD_FLOOR, displacement_noise_scales, endpoint_noise_scales,
    median_endpoint_variance, median_execution_variance,
};
pub use basis::{DistortionBasis, OutputCoordinates, RepresentationBasis};
pub use distortion_data::{DistortionData, Outcome};
pub use environment::EnvironmentLabel;
pub use episode::{Episode, EpisodeError, EpisodeId, EpisodeInteraction, RepertoireId};
pub use layout::OfflinePaths;
pub use priors::{GpParams, PriorInteraction, PriorSample, PriorSamples};
pub use repertoire::{GENE_COUNT, Gait, Grid, Offer, Repertoire, RepertoireError, UPGRADE_COMMAND};
pub use representation::{ArcDistortion, DisplacementDistortion, Representation};
pub use scenario::{Scenario, ScenarioError};
pub use summary::{DirectionCoverage, RepertoireSummary};
pub use trajectory::{TrajectoryError, TrajectoryPoint};
