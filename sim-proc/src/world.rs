//! The robot in the maze, as the world sees it: it executes the commanded
//! gait in its environment, places the motion in the maze, sends the robot
//! back on a collision (which costs a second step, Sec. V-E), and counts the
//! steps. The in-process experiment and the live simulator process both run
//! this, so they agree step for step.

use dynamics::{
    ArcParams, Episode, EpisodeId, EpisodeInteraction, Repertoire, RepertoireId, fit_arc,
};
use maze::{Maze, MotionError, Observation, Outcome, Point, Pose};
use serde::{Deserialize, Serialize};

use robot::Environment;
use robot::Genes;
use robot::SimError;
use robot::{Execution, execute};

/// Robot radius (Sec. V-E): closer than this to a wall is a collision. The
/// paper's value, defined once in the maze; this name stays for `main.rs`.
pub use maze::PAPER_ROBOT_RADIUS as ROBOT_RADIUS;

/// Step budget of one maze episode by default. The paper's robots need 21 to
/// 41 steps on average (Table II); 100 leaves room for a poor model.
pub const DEFAULT_MAX_STEPS: usize = 100;

/// Steps a collision costs: the step itself and one to return (Sec. V-E).
pub const COLLISION_STEPS: usize = 2;

/// One executed gait of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// The gait executed.
    pub gait: usize,
    /// The displacement the learner predicted for it (robot frame).
    pub predicted: [f64; 2],
    /// The turn the learner predicted for its path, radians: with
    /// `predicted`, the arc the planner tested for collisions (NaN when no
    /// table came with the command, as `predicted`).
    pub predicted_turn: f64,
    /// The displacement observed (robot frame).
    pub observed: [f64; 2],
    /// The change of heading over the execution, radians.
    pub yaw_change: f64,
    /// The arc fitted to the executed trajectory (Sec. IV-C).
    pub arc: ArcParams,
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

    /// Distance travelled in `maze` (Table II's): the straight distance
    /// from pose to pose of every move that did not collide, the move that
    /// reached the exit counted up to where it crosses the exit line. (Pose
    /// to pose, as the paper's figures imply: 57-61 m for an exit 55.4 m
    /// along the suggested path; a legged gait's sway would add several
    /// metres more along the trajectories.)
    pub fn travelled(&self, maze: &Maze) -> f64 {
        let exit = maze.exit();
        let mut at = self.start.position();
        let mut total = 0.0;
        for s in &self.steps {
            let move_ = maze::Segment::new(at, s.pose.position());
            if self.steps_to_exit.is_some()
                && let Some(t) = move_.first_meeting(&exit)
            {
                return total + t * move_.length();
            }
            total += move_.length();
            at = move_.b;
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

    /// The episode as the robot uploads it to the archive (Sec. IV-D): each
    /// executed gait with its observed displacement, yaw change, fitted arc
    /// and collision. An episode without a step has nothing to learn from
    /// (and the archive refuses empty episodes).
    pub fn to_episode(
        &self,
        id: EpisodeId,
        repertoire: RepertoireId,
        recorded_at_ms: u64,
    ) -> Result<Episode, RecordError> {
        if self.steps.is_empty() {
            return Err(RecordError::Empty);
        }
        let interactions = self
            .steps
            .iter()
            .map(|s| {
                Ok(EpisodeInteraction {
                    gait: u32::try_from(s.gait).map_err(|_| RecordError::Gait(s.gait))?,
                    displacement: s.observed,
                    yaw_change: s.yaw_change,
                    arc: s.arc,
                    collided: s.collided,
                })
            })
            .collect::<Result<_, RecordError>>()?;
        Ok(Episode {
            id,
            robot: id.robot(),
            repertoire,
            recorded_at_ms,
            interactions,
        })
    }
}

/// Why a record cannot become an archive episode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// No step was executed.
    #[error("the episode has no step")]
    Empty,
    /// A gait index that no repertoire file can hold (records read from a
    /// damaged file).
    #[error("gait index {0} is out of range")]
    Gait(usize),
}

/// What one commanded gait did.
#[derive(Clone, Debug)]
pub struct WorldStep {
    /// The gait executed.
    pub gait: usize,
    /// The execution, in the robot frame at its start.
    pub execution: Execution,
    /// The turn of the executed path (omega of its arc fit x the duration).
    pub turn: f64,
    /// The arc fitted to the executed path (Eq. 32-35).
    pub arc: dynamics::ArcParams,
    /// Where it left the robot (or that it collided and was sent back).
    pub outcome: Outcome,
    /// Steps used so far in the episode, collisions counting [`COLLISION_STEPS`].
    pub steps_used: usize,
}

/// Why a command could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The gait index is not in the repertoire.
    #[error("unknown gait {gait}: the repertoire has {gaits}")]
    UnknownGait {
        /// The index commanded.
        gait: usize,
        /// Gaits in the repertoire.
        gaits: usize,
    },
    /// The episode is over (exit reached or step budget spent).
    #[error("the episode is over")]
    Finished,
    /// A journal does not describe a run this world can resume.
    #[error("the journal cannot be resumed: {0}")]
    Resume(&'static str),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The executed trajectory could not be fitted with an arc.
    #[error(transparent)]
    Arc(#[from] dynamics::ArcFitError),
    /// The motion could not be placed in the maze.
    #[error(transparent)]
    Motion(#[from] MotionError),
}

/// One robot's episode in the maze.
#[derive(Clone, Debug)]
pub struct MazeWorld {
    maze: Maze,
    robot_radius: f64,
    environment: Environment,
    genes: Vec<Genes>,
    pose: Pose,
    steps_used: usize,
    max_steps: usize,
    seed: u64,
    reached_exit: bool,
    trajectory: Vec<[f64; 2]>,
    record: EpisodeRecord,
}

impl MazeWorld {
    /// A robot at `start` in `maze`, with `repertoire`'s gaits, in
    /// `environment`, for at most `max_steps` steps; `seed` drives the
    /// perturbation (each step its own stream).
    pub fn new(
        maze: Maze,
        robot_radius: f64,
        environment: Environment,
        repertoire: &Repertoire,
        start: Pose,
        max_steps: usize,
        seed: u64,
    ) -> Result<Self, WorldError> {
        environment.validate()?;
        let genes = repertoire
            .gaits()
            .iter()
            .map(|g| Genes::new(g.genes))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            maze,
            robot_radius,
            environment,
            genes,
            pose: start,
            steps_used: 0,
            max_steps,
            seed,
            reached_exit: false,
            trajectory: Vec::new(),
            record: EpisodeRecord {
                start,
                steps: Vec::new(),
                steps_to_exit: None,
            },
        })
    }

    /// This world after the steps a journal holds (see [`crate::journal`]),
    /// each with whether it reached the exit: the pose, the step count and
    /// the record are as they were after the last, so the episode goes on
    /// exactly as if the process had not been replaced.
    pub fn resume(
        mut self,
        steps: impl IntoIterator<Item = (StepRecord, bool)>,
    ) -> Result<Self, WorldError> {
        for (step, reached_exit) in steps {
            if self.is_finished() {
                return Err(WorldError::Finished);
            }
            if step.gait >= self.genes.len() {
                return Err(WorldError::UnknownGait {
                    gait: step.gait,
                    gaits: self.genes.len(),
                });
            }
            self.steps_used = step.steps_used;
            self.pose = step.pose;
            self.reached_exit = reached_exit;
            if reached_exit {
                self.record.steps_to_exit = Some(step.steps_used);
            }
            self.record.steps.push(step);
        }
        Ok(self)
    }

    /// The robot's pose now.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Steps used so far.
    pub fn steps_used(&self) -> usize {
        self.steps_used
    }

    /// Whether the robot has reached the exit.
    pub fn reached_exit(&self) -> bool {
        self.reached_exit
    }

    /// Whether the episode is over: exit reached or step budget spent.
    pub fn is_finished(&self) -> bool {
        self.reached_exit || self.steps_used >= self.max_steps
    }

    /// The maze.
    pub fn maze(&self) -> &Maze {
        &self.maze
    }

    /// The episode so far.
    pub fn record(&self) -> &EpisodeRecord {
        &self.record
    }

    /// The episode, when it is over (or abandoned).
    pub fn into_record(self) -> EpisodeRecord {
        self.record
    }

    /// Executes `gait` from the current pose; `predicted` and
    /// `predicted_turn` are the displacement and turn the robot's model
    /// expected of it (kept in the record for the prediction error and for
    /// recordings of the planned arc).
    pub fn step(
        &mut self,
        gait: usize,
        predicted: [f64; 2],
        predicted_turn: f64,
    ) -> Result<WorldStep, WorldError> {
        if self.is_finished() {
            return Err(WorldError::Finished);
        }
        let genes = self.genes.get(gait).ok_or(WorldError::UnknownGait {
            gait,
            gaits: self.genes.len(),
        })?;
        let step_seed =
            self.seed ^ (self.steps_used as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let execution = execute(genes, &self.environment, step_seed)?;
        let arc = fit_arc(&execution.trajectory)?.params;
        let turn = arc.omega * dynamics::EXECUTION_DURATION;
        self.trajectory.clear();
        self.trajectory
            .extend(execution.trajectory.iter().map(|p| [p.x, p.y]));
        let outcome = self.maze.place_motion(
            self.pose,
            &Observation {
                displacement: execution.displacement,
                yaw_change: execution.yaw_change,
                trajectory: &self.trajectory,
            },
            self.robot_radius,
        )?;
        self.steps_used += if outcome.collided() {
            COLLISION_STEPS
        } else {
            1
        };
        let from = self.pose;
        self.reached_exit = outcome.reached_exit();
        self.pose = outcome.pose();
        let (collided, collision_piece) = match outcome {
            Outcome::Collided { piece, .. } => (true, Some(piece)),
            Outcome::Moved { .. } => (false, None),
        };
        self.record.steps.push(StepRecord {
            gait,
            predicted,
            predicted_turn,
            observed: execution.displacement,
            yaw_change: execution.yaw_change,
            arc,
            collided,
            collision_piece,
            pose: self.pose,
            steps_used: self.steps_used,
            effective_distance: self.maze.effective_distance(self.pose.position()),
            path: execution
                .trajectory
                .iter()
                .map(|p| from.to_world(Point::new(p.x, p.y)))
                .collect(),
        });
        if self.reached_exit {
            self.record.steps_to_exit = Some(self.steps_used);
        }
        Ok(WorldStep {
            gait,
            execution,
            turn,
            arc,
            outcome,
            steps_used: self.steps_used,
        })
    }
}

/// A run's episode records as an artifact file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecords(pub Vec<EpisodeRecord>);

impl dynamics::Artifact for EpisodeRecords {
    const KIND: dynamics::ArtifactKind = dynamics::ArtifactKind::EpisodeRecords;
    // 2: steps carry their yaw change and fitted arc; 3: their predicted turn.
    const FORMAT_VERSION: u32 = 3;
}

/// Writes `records` to `path` (atomically).
pub fn save_records(
    records: &[EpisodeRecord],
    path: impl AsRef<std::path::Path>,
) -> Result<(), dynamics::ArtifactError> {
    dynamics::artifact::save(&EpisodeRecords(records.to_vec()), path)
}

/// Reads records written by [`save_records`].
pub fn load_records(
    path: impl AsRef<std::path::Path>,
) -> Result<Vec<EpisodeRecord>, dynamics::ArtifactError> {
    dynamics::artifact::load::<EpisodeRecords>(path).map(|r| r.0)
}

/// The starts and perturbation seeds of `count` episodes from `seed`: the
/// maze's start sampler, and one seed per episode. Every way of running an
/// experiment (in one process or live) uses this, so the same seed means the
/// same episodes.
pub fn episode_plan(maze: &Maze, seed: u64, count: usize) -> Vec<(Pose, u64)> {
    maze.start_sampler(seed)
        .take(count)
        .enumerate()
        .map(|(i, start)| (start, seed.wrapping_add(1 + i as u64) << 20))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(gait: usize) -> StepRecord {
        StepRecord {
            gait,
            predicted: [0.0; 2],
            predicted_turn: 0.0,
            observed: [0.5, 0.1],
            yaw_change: 0.2,
            arc: ArcParams::new(0.1, 0.05, 0.02),
            collided: false,
            collision_piece: None,
            pose: Pose::new(0.5, 0.1, 0.2),
            steps_used: 1,
            effective_distance: 0.5,
            path: Vec::new(),
        }
    }

    #[test]
    fn a_record_becomes_an_episode_or_says_why_not() {
        let id = EpisodeId::new(1, 2, 3);
        let mut record = EpisodeRecord {
            start: Pose::default(),
            steps: Vec::new(),
            steps_to_exit: None,
        };
        assert_eq!(
            record.to_episode(id, RepertoireId(9), 0),
            Err(RecordError::Empty)
        );
        record.steps.push(step(4));
        let episode = record.to_episode(id, RepertoireId(9), 7).unwrap();
        assert_eq!(episode.interactions[0].gait, 4);
        assert_eq!((episode.robot, episode.recorded_at_ms), (1, 7));
        // A gait index no repertoire file can hold (a damaged records
        // file): an error, never a silently wrong gait.
        record.steps.push(step(u32::MAX as usize + 1));
        assert_eq!(
            record.to_episode(id, RepertoireId(9), 7),
            Err(RecordError::Gait(u32::MAX as usize + 1))
        );
    }

    #[test]
    fn the_distance_travelled_stops_at_the_exit_and_skips_collisions() {
        let maze = Maze::paper();
        let exit = maze.exit();
        // Two metres short of the exit's middle, then two moves across it.
        let mid = exit.at(0.5);
        let at = |dx: f64, collided: bool, from: Pose| StepRecord {
            collided,
            pose: if collided {
                from
            } else {
                Pose::new(mid.x + dx, mid.y, 0.0)
            },
            ..step(0)
        };
        let start = Pose::new(mid.x + 2.0, mid.y, 0.0);
        let steps = vec![
            at(1.0, false, start),
            at(0.0, true, Pose::new(mid.x + 1.0, mid.y, 0.0)),
            at(-1.0, false, start),
        ];
        let record = EpisodeRecord {
            start,
            steps: steps.clone(),
            steps_to_exit: Some(4),
        };
        // 1 m, nothing for the collision, 1 m of the last 2 m move.
        assert!(
            (record.travelled(&maze) - 2.0).abs() < 1e-9,
            "{}",
            record.travelled(&maze)
        );
        // Not reached: every move counts whole.
        let unfinished = EpisodeRecord {
            steps_to_exit: None,
            ..record
        };
        assert!((unfinished.travelled(&maze) - 3.0).abs() < 1e-9);
    }
}
