//! One maze episode in one process (Sec. V-E): plan, execute, observe, learn,
//! until the exit or the step budget.

use dynamics::Repertoire;
use learner_proc::{Interaction, Learner};
use maze::{Point, Pose};
use planner_proc::{Hints, Observation, Outcome, Planner};
use sim_proc::{Environment, Genes, execute};

/// Step budget of one episode by default. The paper's robots need 21 to 41
/// steps on average (Table II); 100 leaves room for a poor model.
pub const DEFAULT_MAX_STEPS: usize = 100;

/// Steps a collision costs: the step itself and one to return (Sec. V-E).
pub const COLLISION_STEPS: usize = 2;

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
    /// The simulator refused the gait or diverged.
    #[error("simulation failed: {0}")]
    Sim(#[from] sim_proc::SimError),
    /// The learner refused the observation.
    #[error("learning failed: {0}")]
    Learn(#[from] learner_proc::LearnError),
    /// The executed trajectory could not be fitted with an arc.
    #[error("arc fit failed: {0}")]
    Arc(#[from] dynamics::ArcFitError),
    /// The planner chose a gait the repertoire does not have.
    #[error("the planner chose gait {0}, not in the repertoire")]
    UnknownGait(usize),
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
    let maze = planner.maze();
    let mut pose = start;
    let mut record = EpisodeRecord {
        start,
        steps: Vec::new(),
        steps_to_exit: None,
    };
    let mut steps_used = 0;
    let mut trajectory = Vec::new();
    // Gaits seen to collide from the current pose: it stays the same until
    // the robot moves, so trying them again would only collide again.
    let mut collided_here: Vec<usize> = Vec::new();
    while steps_used < max_steps {
        let table = learner.predictions();
        let choice = planner.choose_with(
            pose,
            &table.mean,
            &Hints {
                turns: Some(&table.turn),
                known_collisions: &collided_here,
            },
        )?;
        let predicted = table.mean[choice.gait];
        let gait = repertoire
            .gait(choice.gait)
            .ok_or(EpisodeError::UnknownGait(choice.gait))?;
        let step_seed = seed ^ (steps_used as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let e = execute(&Genes::new(gait.genes)?, environment, step_seed)?;
        trajectory.clear();
        trajectory.extend(e.trajectory.iter().map(|p| [p.x, p.y]));
        let outcome = planner.observe(
            pose,
            &Observation {
                displacement: e.displacement,
                yaw_change: e.yaw_change,
                trajectory: &trajectory,
            },
        )?;
        let turn = dynamics::fit_arc(&e.trajectory)
            .map(|fit| fit.params.omega * dynamics::EXECUTION_DURATION)?;
        learner.observe(&Interaction {
            gait: choice.gait,
            displacement: e.displacement,
            turn,
        })?;
        let collided = outcome.collided();
        if collided {
            collided_here.push(choice.gait);
        } else {
            collided_here.clear();
        }
        let collision_piece = match outcome {
            Outcome::Collided { piece, .. } => Some(piece),
            Outcome::Moved { .. } => None,
        };
        steps_used += if collided { COLLISION_STEPS } else { 1 };
        let (sin, cos) = pose.theta.sin_cos();
        let path = trajectory
            .iter()
            .map(|[x, y]| Point::new(pose.x + cos * x - sin * y, pose.y + sin * x + cos * y))
            .collect();
        let reached = outcome.reached_exit();
        pose = match outcome {
            Outcome::Moved { pose, .. } | Outcome::Collided { pose, .. } => pose,
        };
        record.steps.push(StepRecord {
            gait: choice.gait,
            predicted,
            observed: e.displacement,
            collided,
            collision_piece,
            pose,
            steps_used,
            effective_distance: maze.effective_distance(pose.position()),
            path,
        });
        if reached {
            record.steps_to_exit = Some(steps_used);
            break;
        }
    }
    Ok(record)
}
