//! One maze episode in one process (Sec. V-E): plan, execute, observe, learn,
//! until the exit or the step budget.

use dynamics::Repertoire;
use learner_proc::{Interaction, Learner};
use maze::Pose;
use planner_proc::{Hints, KnownCollisions, Planner};
use robot::Environment;
use sim_proc::world::{MazeWorld, WorldError};

pub use sim_proc::world::{COLLISION_STEPS, DEFAULT_MAX_STEPS, EpisodeRecord, StepRecord};

/// Why an episode stopped early.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The planner found no usable prediction.
    #[error("planning failed: {0}")]
    Plan(#[from] planner_proc::PlanError),
    /// The world could not carry out the command.
    #[error("simulation failed: {0}")]
    World(#[from] WorldError),
    /// The learner refused the observation.
    #[error("learning failed: {0}")]
    Learn(#[from] learner_proc::LearnError),
}

/// One episode and what the learner believed along it.
#[derive(Clone, Debug)]
pub struct EpisodeRun {
    /// The episode.
    pub record: EpisodeRecord,
    /// A mixture learner's weights behind each step's table, in step order
    /// (empty for other learners).
    pub weights: Vec<Vec<f64>>,
}

/// Runs one episode from `start`. `seed` drives the simulator's perturbation
/// (each step gets its own stream of it).
pub fn run_episode(
    repertoire: &Repertoire,
    planner: &Planner,
    learner: &mut dyn Learner,
    environment: &Environment,
    start: Pose,
    max_steps: usize,
    seed: u64,
) -> Result<EpisodeRun, EpisodeError> {
    learner.reset();
    let mut world = MazeWorld::new(
        planner.maze().clone(),
        planner.config().robot_radius,
        *environment,
        repertoire,
        start,
        max_steps,
        seed,
    )?;
    // The planner process keeps the same memory (`PlannerNode`).
    let mut known = KnownCollisions::new();
    let mut weights = Vec::new();
    while !world.is_finished() {
        let table = learner.predictions();
        if !table.weights.is_empty() {
            weights.push(table.weights.clone());
        }
        let choice = planner.choose_with(
            world.pose(),
            &table.mean,
            &Hints {
                turns: Some(&table.turn),
                known_collisions: known.gaits(),
                variances: table.model_variance.then_some(&table.variance[..]),
            },
        )?;
        let step = world.step(
            choice.gait,
            table.mean[choice.gait],
            table.turn[choice.gait],
        )?;
        learner.observe(&Interaction {
            gait: choice.gait,
            displacement: step.execution.displacement,
            turn: step.turn,
            arc: Some(step.arc),
        })?;
        known.observe(choice.gait, step.outcome.collided());
    }
    Ok(EpisodeRun {
        record: world.into_record(),
        weights,
    })
}
