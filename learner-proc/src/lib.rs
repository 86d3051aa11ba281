//! Online learning of how every gait of the repertoire moves the robot now.
//!
//! After every interaction (a gait executed and its displacement observed) a
//! learner updates its model and publishes a [`PredictionTable`]: the mean and
//! variance of (dx, dy) for every gait. The learners:
//!
//! - [`RteLearner`], the RTE baseline (Sec. III-A, V-E): one GP per output,
//!   prior mean the gait's simulated displacement, input its simulated (x, y),
//!   Matern 1/2 with signal variance 4;
//! - [`NoLearning`], which always predicts the simulated outcomes.
//!
//! - [`MixtureLearner`] (`dpmm-xy`, `dpmm-arc`), the infinite mixture of
//!   GPs of Sec. IV-E over an adaptation system's clusters and a
//!   new-situation term (RTE, or [`ArcRte`] for arcs).
//!
//! This crate knows the repertoire and the GP library; it must not know the
//! simulator, the maze or the planner. The process is [`LearnerNode`],
//! plain state fed the messages' plain values; only [`serve`], the thin pump
//! between it and iceoryx2, knows IPC (through `ipc-ports`).

pub mod calibration;
pub mod cli;
mod mixture;
pub mod node;
mod rte;
pub mod serve;
pub mod switch;
pub mod weights_log;

pub use node::LearnerNode;

pub use mixture::{ARC_RTE_NOISE_FACTOR, ArcRte, MixtureContext, MixtureInputs, MixtureLearner};
pub use rte::{RteConfig, RteLearner};

/// The online models a robot can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Model {
    /// RTE (Sec. III-A): GPs with the simulated outcomes as prior mean.
    Rte,
    /// No learning: always the simulated outcomes.
    None,
    /// The infinite mixture of GPs (Sec. IV-E) in the displacement
    /// representation: needs an adaptation system.
    #[value(name = "dpmm-xy")]
    DpmmXy,
    /// The infinite mixture of GPs in the arc representation: needs an arc
    /// adaptation system and the arc of every interaction.
    #[value(name = "dpmm-arc")]
    DpmmArc,
}

impl Model {
    /// The name used in tables.
    pub fn name(self) -> &'static str {
        match self {
            Model::Rte => "rte",
            Model::None => "none",
            Model::DpmmXy => "dpmm-xy",
            Model::DpmmArc => "dpmm-arc",
        }
    }

    /// The representation of the adaptation systems this model mixes over
    /// (none for a model that is no mixture).
    pub fn representation(self) -> Option<dynamics::Representation> {
        match self {
            Model::DpmmXy => Some(dynamics::Representation::Displacement),
            Model::DpmmArc => Some(dynamics::Representation::Arc),
            Model::Rte | Model::None => None,
        }
    }

    /// The mixture that mixes over systems of `representation`.
    pub fn mixture_of(representation: dynamics::Representation) -> Self {
        match representation {
            dynamics::Representation::Displacement => Model::DpmmXy,
            dynamics::Representation::Arc => Model::DpmmArc,
        }
    }

    /// A fresh learner of this kind over `repertoire`, for episodes of at
    /// most `max_steps` interactions.
    pub fn learner(
        self,
        repertoire: &Repertoire,
        max_steps: usize,
    ) -> Result<Box<dyn Learner + Send>, LearnError> {
        self.learner_with(repertoire, max_steps, None)
    }

    /// [`Self::learner`], with the adaptation system a mixture needs.
    pub fn learner_with(
        self,
        repertoire: &Repertoire,
        max_steps: usize,
        mixture: Option<&MixtureInputs>,
    ) -> Result<Box<dyn Learner + Send>, LearnError> {
        self.learner_with_rte(
            repertoire,
            mixture,
            RteConfig {
                capacity: max_steps,
                ..RteConfig::default()
            },
        )
    }

    /// [`Self::learner_with`] with RTE's configuration `rte` (for `rte`, and
    /// the new situation of `dpmm-xy`); its capacity is every model's.
    pub fn learner_with_rte(
        self,
        repertoire: &Repertoire,
        mixture: Option<&MixtureInputs>,
        rte: RteConfig,
    ) -> Result<Box<dyn Learner + Send>, LearnError> {
        Ok(match self {
            Model::DpmmXy | Model::DpmmArc => {
                let inputs = mixture.ok_or_else(|| {
                    LearnError::Repertoire(format!(
                        "{} needs an adaptation system and its offline directory",
                        self.name()
                    ))
                })?;
                if self.representation() != Some(inputs.system.representation) {
                    return Err(LearnError::Repertoire(format!(
                        "{} needs a {} adaptation system; this one is {}",
                        self.name(),
                        if self == Model::DpmmXy {
                            "displacement"
                        } else {
                            "arc"
                        },
                        match inputs.system.representation {
                            dynamics::Representation::Displacement => "displacement",
                            dynamics::Representation::Arc => "arc",
                        }
                    )));
                }
                Box::new(MixtureLearner::with_rte(repertoire, inputs, rte)?)
            }
            Model::Rte => Box::new(RteLearner::new(repertoire, rte)?),
            Model::None => Box::new(NoLearning::new(repertoire)?),
        })
    }
}

use dynamics::{ArcParams, Repertoire};

/// Mean and variance of the displacement of every gait, in the robot frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictionTable {
    /// Predicted (dx, dy) of gait `i`.
    pub mean: Vec<[f64; 2]>,
    /// Predictive variance of dx and dy of gait `i`: the model's (the GP's
    /// latent variance, the mixture's total variance), without the
    /// execution noise. Zeros when `model_variance` is false.
    pub variance: Vec<[f64; 2]>,
    /// Whether `variance` is the model's predictive variance (RTE, the
    /// mixtures) rather than zeros standing for none (the repertoire's own
    /// displacements): a planner that plans with the variances refuses a
    /// table without them.
    pub model_variance: bool,
    /// Predicted turn of gait `i`'s path over the execution, radians
    /// (anticlockwise positive): the shape a planner can test for collisions.
    /// Displacement learners keep the simulated one (omega of the arc fit x
    /// the execution's duration).
    pub turn: Vec<f64>,
    /// The mixture weights behind the table (Eq. 53): one per cluster of
    /// the adaptation system, then the new situation's; empty for a learner
    /// that is no mixture.
    pub weights: Vec<f64>,
}

impl PredictionTable {
    /// The deployment baselines of `repertoire` (the mean perturbed outcome
    /// of each gait, `dynamics::Baseline`) with zero variance; an error if a
    /// gait has none.
    pub fn from_repertoire(repertoire: &Repertoire) -> Result<Self, LearnError> {
        let baselines = repertoire
            .baselines()
            .map_err(|e| LearnError::Repertoire(e.to_string()))?;
        Ok(Self {
            mean: baselines.iter().map(|b| b.displacement).collect(),
            variance: vec![[0.0; 2]; baselines.len()],
            model_variance: false,
            turn: baselines
                .iter()
                .map(|b| b.arc.omega * dynamics::EXECUTION_DURATION)
                .collect(),
            weights: Vec::new(),
        })
    }

    /// Gaits in the table.
    pub fn len(&self) -> usize {
        self.mean.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.mean.is_empty()
    }
}

/// One interaction: a gait executed and what it did (robot frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interaction {
    /// The gait executed.
    pub gait: usize,
    /// Its displacement (dx, dy).
    pub displacement: [f64; 2],
    /// The turn of its path over the execution, radians (omega x duration of
    /// the arc fit), for [`PredictionTable::turn`].
    pub turn: f64,
    /// The arc fitted to its path (Eq. 32-35), when the source measured it:
    /// `dpmm-arc` learns from it, the other models do not need it.
    pub arc: Option<ArcParams>,
}

impl Interaction {
    /// An interaction whose path turn and arc are unknown (taken as
    /// straight).
    pub fn displacement_only(gait: usize, displacement: [f64; 2]) -> Self {
        Self {
            gait,
            displacement,
            turn: 0.0,
            arc: None,
        }
    }

    /// An interaction with the arc fitted to its path; the turn is the arc's
    /// (omega x the execution's duration), as the simulator reports it.
    pub fn with_arc(gait: usize, displacement: [f64; 2], arc: ArcParams) -> Self {
        Self {
            gait,
            displacement,
            turn: arc.omega * dynamics::EXECUTION_DURATION,
            arc: Some(arc),
        }
    }
}

/// What a learner refuses.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The gait index is not in the repertoire.
    #[error("unknown gait {gait}: the repertoire has {gaits}")]
    UnknownGait {
        /// The index received.
        gait: usize,
        /// Gaits in the repertoire.
        gaits: usize,
    },
    /// The observed displacement or turn is not finite.
    #[error("observed displacement {0:?} or turn {1} is not finite")]
    NotFinite([f64; 2], f64),
    /// The observed arc is not finite.
    #[error("observed arc {0:?} is not finite")]
    ArcNotFinite(ArcParams),
    /// The model learns from arcs and the interaction has none.
    #[error("{0} learns from the arc of every interaction, and this one has none")]
    NoArc(&'static str),
    /// The episode is longer than the learner was sized for.
    #[error("episode longer than the learner's capacity of {0} interactions")]
    Full(usize),
    /// The GP refused (for example a singular update).
    #[error(transparent)]
    Gp(#[from] gp::GpError),
    /// The repertoire cannot be learned from.
    #[error("unusable repertoire: {0}")]
    Repertoire(String),
}

/// A model of the robot's current dynamics, updated one interaction at a time.
pub trait Learner {
    /// A short name for tables and logs.
    fn name(&self) -> &'static str;
    /// Forgets the episode: back to the prior.
    fn reset(&mut self);
    /// Learns what one executed gait did.
    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError>;
    /// The current predictions for every gait.
    fn predictions(&self) -> &PredictionTable;
    /// Interactions learned since the last reset.
    fn observations(&self) -> usize;
}

/// The "no learning" baseline: always the gaits' deployment baselines.
#[derive(Clone, Debug)]
pub struct NoLearning {
    table: PredictionTable,
    observations: usize,
}

impl NoLearning {
    /// Predicts `repertoire`'s deployment baselines forever.
    pub fn new(repertoire: &Repertoire) -> Result<Self, LearnError> {
        Ok(Self {
            table: PredictionTable::from_repertoire(repertoire)?,
            observations: 0,
        })
    }
}

impl Learner for NoLearning {
    fn name(&self) -> &'static str {
        "none"
    }

    fn reset(&mut self) {
        self.observations = 0;
    }

    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError> {
        check_observation(interaction, self.table.len())?;
        self.observations += 1;
        Ok(())
    }

    fn predictions(&self) -> &PredictionTable {
        &self.table
    }

    fn observations(&self) -> usize {
        self.observations
    }
}

pub(crate) fn check_observation(i: &Interaction, gaits: usize) -> Result<(), LearnError> {
    if i.gait >= gaits {
        return Err(LearnError::UnknownGait {
            gait: i.gait,
            gaits,
        });
    }
    if !(i.displacement.iter().all(|v| v.is_finite()) && i.turn.is_finite()) {
        return Err(LearnError::NotFinite(i.displacement, i.turn));
    }
    if let Some(arc) = i.arc.filter(|a| !a.is_finite()) {
        return Err(LearnError::ArcNotFinite(arc));
    }
    Ok(())
}
