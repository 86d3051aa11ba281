//! One maze episode in one process (Sec. V-E): plan, execute, observe, learn,
//! until the exit or the step budget.

use dynamics::Repertoire;
use learner_proc::{Interaction, Learner};
use maze::{Point, Pose};
use planner_proc::{Hints, Outcome, Planner};
use sim_proc::Environment;
use sim_proc::world::{MazeWorld, WorldError};

/// Step budget of one episode by default. The paper's robots need 21 to 41
/// steps on average (Table II); 100 leaves room for a poor model.
pub const DEFAULT_MAX_STEPS: usize = 100;

pub use sim_proc::world::COLLISION_STEPS;

/// One executed gait of an episode.
#[derive(Clone, Debug)]
pub struct StepRecord {
    /// The gait executed.
    pub gait: usize,
    /// The displacement the learner predicted for it (robot frame).
    pub predicted: [f64; 2],
    /// The displacement observed (robot frame).
    pub observed: [f64; 2],
    /// Whether the motion hit a wall (the robot then returned).
    pub collided: bool,
    /// For a collision, the first colliding piece of the executed path
    /// (0 = at the start, `i` = the piece ending at trajectory sample `i`).
    pub collision_piece: Option<usize>,
    /// The pose after the step (the previous pose after a collision).
    pub pose: Pose,
    /// Steps used so far, collisions counting [`COLLISION_STEPS`].
    pub steps_used: usize,
    /// Effective distance of the pose after the step.
    pub effective_distance: f64,
    /// The executed trajectory in the maze frame, for figures.
    pub path: Vec<Point>,
}

/// A whole episode.
#[derive(Clone, Debug)]
pub struct EpisodeRecord {
    /// Where the robot started.
    pub start: Pose,
    /// Every executed gait in order.
    pub steps: Vec<StepRecord>,
    /// Steps used when the exit was reached, if it was.
    pub steps_to_exit: Option<usize>,
}

impl EpisodeRecord {
    /// Steps used in all.
    pub fn steps_used(&self) -> usize {
        self.steps.last().map_or(0, |s| s.steps_used)
    }

    /// Collisions.
    pub fn collisions(&self) -> usize {
        self.steps.iter().filter(|s| s.collided).count()
    }

    /// Distance travelled: the length of every move that did not collide.
    pub fn travelled(&self) -> f64 {
        let mut at = self.start.position();
        let mut total = 0.0;
        for s in &self.steps {
            let p = s.pose.position();
            total += at.distance(p);
            at = p;
        }
        total
    }

    /// Root-mean-square error of the predicted displacement of the executed
    /// gaits (Table II's "model prediction error").
    pub fn prediction_rmse(&self) -> f64 {
        if self.steps.is_empty() {
            return 0.0;
        }
        let sum: f64 = self
            .steps
            .iter()
            .map(|s| {
                (s.predicted[0] - s.observed[0]).powi(2) + (s.predicted[1] - s.observed[1]).powi(2)
            })
            .sum();
        (sum / self.steps.len() as f64).sqrt()
    }
}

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
) -> Result<EpisodeRecord, EpisodeError> {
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
    let mut record = EpisodeRecord {
        start,
        steps: Vec::new(),
        steps_to_exit: None,
    };
    // Gaits seen to collide from the current pose: it stays the same until
    // the robot moves, so trying them again would only collide again.
    let mut collided_here: Vec<usize> = Vec::new();
    while !world.is_finished() {
        let from = world.pose();
        let table = learner.predictions();
        let choice = planner.choose_with(
            from,
            &table.mean,
            &Hints {
                turns: Some(&table.turn),
                known_collisions: &collided_here,
            },
        )?;
        let predicted = table.mean[choice.gait];
        let step = world.step(choice.gait)?;
        let e = &step.execution;
        learner.observe(&Interaction {
            gait: choice.gait,
            displacement: e.displacement,
            turn: step.turn,
        })?;
        let (collided, collision_piece) = match step.outcome {
            Outcome::Collided { piece, .. } => (true, Some(piece)),
            Outcome::Moved { .. } => (false, None),
        };
        if collided {
            collided_here.push(choice.gait);
        } else {
            collided_here.clear();
        }
        let pose = step.outcome.pose();
        record.steps.push(StepRecord {
            gait: choice.gait,
            predicted,
            observed: e.displacement,
            collided,
            collision_piece,
            pose,
            steps_used: step.steps_used,
            effective_distance: planner.maze().effective_distance(pose.position()),
            path: e
                .trajectory
                .iter()
                .map(|p| from.to_world(Point::new(p.x, p.y)))
                .collect(),
        });
        if step.outcome.reached_exit() {
            record.steps_to_exit = Some(step.steps_used);
        }
    }
    Ok(record)
}
