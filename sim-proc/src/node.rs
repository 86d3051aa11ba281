//! The simulator process as plain state fed plain messages: [`SimNode`]
//! holds the run's episodes (the robot's [`MazeWorld`] in each), takes
//! prediction tables and commands, executes each command and says what to
//! publish. [`crate::serve`] only moves messages between it and iceoryx2 and
//! writes the journal, so every rule here is tested without IPC.

use dynamics::Repertoire;
use ipc_types::{
    Command, Expected, GaitPrediction, Interaction, MessageHeader, PredictionTableHeader,
    ValidationError,
};
use maze::{Maze, Pose};
use robot::Environment;

use crate::journal::JournalEntry;
use crate::world::{EpisodeRecord, MazeWorld, StepRecord, WorldError};

/// What the run is: the same for a process that resumes it.
#[derive(Clone, Debug)]
pub struct RunPlan {
    /// The robot.
    pub robot: u32,
    /// The maze.
    pub maze: Maze,
    /// Robot radius for collisions.
    pub robot_radius: f64,
    /// The environment the robot is in.
    pub environment: Environment,
    /// Each episode's start and perturbation seed, in order.
    pub episodes: Vec<(Pose, u64)>,
    /// Step budget per episode.
    pub max_steps: usize,
}

/// Where the robot is: what its state message says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Position {
    /// The episode.
    pub episode: u64,
    /// The step about to be executed (interactions so far in the episode).
    pub step: u32,
    /// The pose.
    pub pose: Pose,
}

/// What a command did.
#[derive(Clone, Debug)]
pub struct Executed {
    /// The interaction to publish (its header's sequence and stamp are the
    /// pump's to set).
    pub interaction: Interaction,
    /// The step, as the journal keeps it.
    pub journal: JournalEntry,
    /// The episode, if this step ended it.
    pub finished: Option<EpisodeRecord>,
}

/// Why a command was not executed.
#[derive(Debug, thiserror::Error)]
pub enum CommandRefused {
    /// Not a valid command for this robot now.
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// A valid command, for another step than the current one.
    #[error("a command for episode {episode} step {step}, at {at:?}")]
    NotNow {
        /// Its episode.
        episode: u64,
        /// Its step.
        step: u32,
        /// Where the robot is (`None`: the run is over).
        at: Option<(u64, u32)>,
    },
    /// The world could not carry it out.
    #[error(transparent)]
    World(#[from] WorldError),
}

/// One robot's world between messages.
#[derive(Debug)]
pub struct SimNode {
    plan: RunPlan,
    repertoire: Repertoire,
    gait_count: u32,
    /// Finished episodes.
    records: Vec<EpisodeRecord>,
    /// The episode in progress (`None` once the run is over).
    world: Option<MazeWorld>,
    /// The table of the current step, for the prediction error.
    table: Option<(u64, u32)>,
    entries: Vec<GaitPrediction>,
}

impl SimNode {
    /// The run `plan` over `repertoire`, at its first episode.
    pub fn new(plan: RunPlan, repertoire: Repertoire) -> Result<Self, WorldError> {
        let gait_count = u32::try_from(repertoire.len()).map_err(|_| WorldError::UnknownGait {
            gait: repertoire.len(),
            gaits: repertoire.len(),
        })?;
        let entries = Vec::with_capacity(repertoire.len());
        let mut node = Self {
            plan,
            repertoire,
            gait_count,
            records: Vec::new(),
            world: None,
            table: None,
            entries,
        };
        node.world = node.world_for(0)?;
        Ok(node)
    }

    /// The run after what a journal holds: the same episodes finished, the
    /// one in progress at the same step. Returns the node and the finished
    /// episodes' upload stamps (`None`: finished but not yet handed to the
    /// uploads), and the last step executed, whose interaction the previous
    /// process may not have published.
    pub fn resume(
        plan: RunPlan,
        repertoire: Repertoire,
        entries: Vec<JournalEntry>,
    ) -> Result<Resumed, WorldError> {
        let mut node = Self::new(plan, repertoire)?;
        let mut stamps: Vec<Option<u64>> = Vec::new();
        let mut last_interaction = None;
        for entry in entries {
            match entry {
                JournalEntry::Step {
                    episode,
                    record,
                    reached_exit,
                } => {
                    let at = node
                        .position()
                        .ok_or(WorldError::Resume("a step after the last episode"))?;
                    if episode != at.episode {
                        return Err(WorldError::Resume("a step of another episode"));
                    }
                    last_interaction =
                        Some(interaction_of(node.plan.robot, episode, at.step, &record));
                    let world = node.world.take().ok_or(WorldError::Finished)?;
                    let world = world.resume([(record, reached_exit)])?;
                    let finished = world.is_finished();
                    node.world = Some(world);
                    if finished {
                        node.end_episode(episode);
                        stamps.push(None);
                    }
                }
                JournalEntry::Finished {
                    episode,
                    recorded_at_ms,
                } => {
                    let stamp = usize::try_from(episode)
                        .ok()
                        .and_then(|e| stamps.get_mut(e))
                        .ok_or(WorldError::Resume("an unfinished episode marked finished"))?;
                    *stamp = Some(recorded_at_ms);
                }
            }
        }
        Ok(Resumed {
            node,
            stamps,
            last_interaction,
        })
    }

    fn world_for(&self, episode: u64) -> Result<Option<MazeWorld>, WorldError> {
        let Some(&(start, seed)) = usize::try_from(episode)
            .ok()
            .and_then(|e| self.plan.episodes.get(e))
        else {
            return Ok(None);
        };
        MazeWorld::new(
            self.plan.maze.clone(),
            self.plan.robot_radius,
            self.plan.environment,
            &self.repertoire,
            start,
            self.plan.max_steps,
            seed,
        )
        .map(Some)
    }

    /// Moves the finished world of `episode` to the records and starts the
    /// next episode.
    fn end_episode(&mut self, episode: u64) -> EpisodeRecord {
        let record = self
            .world
            .take()
            .map(MazeWorld::into_record)
            .unwrap_or_else(|| EpisodeRecord {
                start: usize::try_from(episode)
                    .ok()
                    .and_then(|e| self.plan.episodes.get(e))
                    .map_or_else(Pose::default, |p| p.0),
                steps: Vec::new(),
                steps_to_exit: None,
            });
        self.records.push(record.clone());
        self.table = None;
        // A plan's episodes were all valid worlds when the run started.
        self.world = self.world_for(episode + 1).ok().flatten();
        record
    }

    /// Where the robot is, or `None` when the run is over.
    pub fn position(&self) -> Option<Position> {
        let world = self.world.as_ref()?;
        Some(Position {
            episode: self.records.len() as u64,
            step: world.record().steps.len() as u32,
            pose: world.pose(),
        })
    }

    /// Finished episodes, in order.
    pub fn records(&self) -> &[EpisodeRecord] {
        &self.records
    }

    /// Gaits in the repertoire.
    pub fn gait_count(&self) -> u32 {
        self.gait_count
    }

    fn expected(&self) -> Option<Expected> {
        let at = self.position()?;
        Some(Expected {
            robot_id: self.plan.robot,
            episode: at.episode,
            min_step: at.step,
            gait_count: self.gait_count,
        })
    }

    /// Takes a prediction table if it is for the current step (it gives the
    /// prediction error of the step's record); any other is ignored.
    pub fn on_table(
        &mut self,
        header: &PredictionTableHeader,
        entries: &[GaitPrediction],
    ) -> Result<bool, ValidationError> {
        let (Some(at), Some(expected)) = (self.position(), self.expected()) else {
            return Ok(false);
        };
        header.validate(entries, &expected)?;
        if (header.header.episode, header.header.step) != (at.episode, at.step) {
            return Ok(false);
        }
        // One buffer for the whole run: no allocation per step.
        self.entries.clear();
        self.entries.extend_from_slice(entries);
        self.table = Some((at.episode, at.step));
        Ok(true)
    }

    /// Whether `command` is for the current step and that step's table has
    /// not arrived (it gives the step's record its prediction).
    pub fn awaits_table(&self, command: &Command) -> bool {
        self.position().is_some_and(|at| {
            let step = (command.header.episode, command.header.step);
            step == (at.episode, at.step) && self.table != Some(step)
        })
    }

    /// Executes a command for the current step.
    pub fn on_command(&mut self, command: &Command) -> Result<Executed, CommandRefused> {
        let at = self.position();
        let not_now = CommandRefused::NotNow {
            episode: command.header.episode,
            step: command.header.step,
            at: at.map(|a| (a.episode, a.step)),
        };
        let (Some(at), Some(expected)) = (at, self.expected()) else {
            return Err(not_now);
        };
        command.validate(&expected)?;
        if (command.header.episode, command.header.step) != (at.episode, at.step) {
            return Err(not_now);
        }
        let gait = command.gait as usize;
        let (predicted, predicted_turn) = match self.table {
            Some(t) if t == (at.episode, at.step) => {
                let e = &self.entries[gait];
                ([e.mean_dx, e.mean_dy], e.turn)
            }
            _ => ([f64::NAN; 2], f64::NAN),
        };
        let world = self.world.as_mut().ok_or(WorldError::Finished)?;
        world.step(gait, predicted, predicted_turn)?;
        let reached_exit = world.reached_exit();
        let record = world
            .record()
            .steps
            .last()
            .cloned()
            .ok_or(WorldError::Finished)?;
        let interaction = interaction_of(self.plan.robot, at.episode, at.step, &record);
        let journal = JournalEntry::Step {
            episode: at.episode,
            record,
            reached_exit,
        };
        let finished = world.is_finished().then(|| self.end_episode(at.episode));
        Ok(Executed {
            interaction,
            journal,
            finished,
        })
    }
}

/// A node rebuilt from a journal (see [`SimNode::resume`]).
#[derive(Debug)]
pub struct Resumed {
    /// The node, where the journal left the run.
    pub node: SimNode,
    /// Each finished episode's upload stamp, `None` where the previous
    /// process had not yet handed it to the uploads.
    pub stamps: Vec<Option<u64>>,
    /// The interaction of the last step journaled: the previous process may
    /// have died before publishing it (a duplicate is stale to everyone).
    pub last_interaction: Option<Interaction>,
}

/// The interaction message of a step record, with the arc fitted to its
/// path as [`MazeWorld::step`] reports it.
fn interaction_of(robot: u32, episode: u64, step: u32, record: &StepRecord) -> Interaction {
    Interaction {
        header: MessageHeader::new(robot, episode, step, 0),
        dx: record.observed[0],
        dy: record.observed[1],
        yaw_change: record.yaw_change,
        arc_v: record.arc.v,
        arc_omega: record.arc.omega,
        arc_phi: record.arc.phi,
        gait: record.gait as u32,
        collided: u8::from(record.collided),
        reserved: [0; 3],
    }
}

#[cfg(test)]
pub(crate) mod fixtures {
    //! A tiny run for the tests of the node and of the command intake.
    use super::*;
    use ipc_types::Command;

    pub(crate) const ROBOT: u32 = 1;
    pub(crate) const MAX_STEPS: usize = 5;

    /// One tiny repertoire for every test here (building it is the slow part).
    pub(crate) fn repertoire() -> Repertoire {
        static REPERTOIRE: std::sync::OnceLock<Repertoire> = std::sync::OnceLock::new();
        REPERTOIRE.get_or_init(::tests::tiny_repertoire).clone()
    }

    pub(crate) fn plan(repertoire: &Repertoire) -> (RunPlan, Repertoire) {
        let maze = Maze::paper();
        let episodes = crate::world::episode_plan(&maze, 3, 2);
        (
            RunPlan {
                robot: ROBOT,
                maze,
                robot_radius: maze::PAPER_ROBOT_RADIUS,
                environment: Environment::default(),
                episodes,
                max_steps: MAX_STEPS,
            },
            repertoire.clone(),
        )
    }

    pub(crate) fn command(at: Position, gait: u32) -> Command {
        Command {
            header: MessageHeader::new(ROBOT, at.episode, at.step, 0),
            gait,
            reserved: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::*;
    use super::*;

    /// Drives `node` to the end of the run with a fixed choice of gait per
    /// step, returning every journal entry and published interaction.
    fn drive(node: &mut SimNode, gaits: u32) -> (Vec<JournalEntry>, Vec<Interaction>) {
        let (mut journal, mut published) = (Vec::new(), Vec::new());
        while let Some(at) = node.position() {
            let gait = (at.episode as u32 * 7 + at.step * 3) % gaits;
            let done = node.on_command(&command(at, gait)).unwrap();
            journal.push(done.journal);
            published.push(done.interaction);
            if done.finished.is_some() {
                journal.push(JournalEntry::Finished {
                    episode: at.episode,
                    recorded_at_ms: 1000 + at.episode,
                });
            }
        }
        (journal, published)
    }

    #[test]
    fn an_episode_ends_at_its_budget_and_the_next_starts_at_step_zero() {
        let repertoire = repertoire();
        let (plan, rep) = plan(&repertoire);
        let mut node = SimNode::new(plan, rep).unwrap();
        let first = node.position().unwrap();
        assert_eq!((first.episode, first.step), (0, 0));
        // A command for another step is refused and executes nothing.
        let mut later = command(first, 0);
        later.header.step = 3;
        assert!(matches!(
            node.on_command(&later),
            Err(CommandRefused::NotNow { .. })
        ));
        let unknown = command(first, node.gait_count());
        assert!(matches!(
            node.on_command(&unknown),
            Err(CommandRefused::Invalid(ValidationError::UnknownGait { .. }))
        ));
        assert_eq!(node.position(), Some(first));
        let mut finished = 0;
        while let Some(at) = node.position() {
            let done = node.on_command(&command(at, 1)).unwrap();
            if let Some(record) = done.finished {
                finished += 1;
                assert!(record.steps_used() >= MAX_STEPS || record.steps_to_exit.is_some());
                if let Some(next) = node.position() {
                    assert_eq!((next.episode, next.step), (at.episode + 1, 0));
                }
            }
        }
        assert_eq!(finished, 2);
        assert_eq!(node.records().len(), 2);
    }

    #[test]
    fn a_table_of_the_current_step_gives_the_record_its_prediction() {
        let repertoire = repertoire();
        let (plan, rep) = plan(&repertoire);
        let mut node = SimNode::new(plan, rep).unwrap();
        let at = node.position().unwrap();
        let entries: Vec<GaitPrediction> = (0..node.gait_count())
            .map(|i| GaitPrediction {
                mean_dx: f64::from(i),
                mean_dy: 0.5,
                var_dx: 0.0,
                var_dy: 0.0,
                turn: 0.0,
            })
            .collect();
        let mut header = PredictionTableHeader {
            header: MessageHeader::new(ROBOT, 0, 1, 0),
            gait_count: node.gait_count(),
            mixture_weight_count: 0,
            system_version: 0,
            variance: ipc_types::TableVariance::Absent as u32,
            reserved: 0,
        };
        assert!(!node.on_table(&header, &entries).unwrap(), "a later step's");
        assert!(node.awaits_table(&command(at, 2)), "no table of step 0 yet");
        header.header.step = 0;
        assert!(node.on_table(&header, &entries).unwrap());
        assert!(!node.awaits_table(&command(at, 2)));
        let done = node.on_command(&command(at, 2)).unwrap();
        let JournalEntry::Step { record, .. } = done.journal else {
            panic!("a step is journaled as a step");
        };
        assert_eq!(record.predicted, [2.0, 0.5]);
    }

    #[test]
    fn a_run_resumed_from_its_journal_at_any_point_ends_as_if_uninterrupted() {
        let repertoire = repertoire();
        let gaits = repertoire.len() as u32;
        let (p, rep) = plan(&repertoire);
        let mut whole = SimNode::new(p.clone(), rep.clone()).unwrap();
        let (journal, published) = drive(&mut whole, gaits);
        assert!(journal.len() > 2 * 2);
        // Killed after any entry: mid-episode, after an episode's last step
        // but before its Finished entry, after it.
        for cut in [1, 3, MAX_STEPS.min(journal.len() - 1), journal.len() - 2] {
            let resumed = SimNode::resume(p.clone(), rep.clone(), journal[..cut].to_vec()).unwrap();
            // The last journaled step is republished, identical.
            let JournalEntry::Step { .. } = &journal[cut - 1] else {
                continue;
            };
            let steps_before = journal[..cut]
                .iter()
                .filter(|e| matches!(e, JournalEntry::Step { .. }))
                .count();
            // The same message but for its time stamp.
            let mut again = resumed.last_interaction.unwrap();
            again.header.timestamp_ns = published[steps_before - 1].header.timestamp_ns;
            assert_eq!(again, published[steps_before - 1]);
            let mut node = resumed.node;
            let (rest, _) = drive(&mut node, gaits);
            // Bit for bit (predictions without a table are NaN, which `==`
            // never equals).
            let bits = |r: &[EpisodeRecord]| postcard::to_allocvec(r).unwrap();
            assert!(
                bits(node.records()) == bits(whole.records()),
                "cut at {cut}: the resumed run differs"
            );
            let steps_after = rest
                .iter()
                .filter(|e| matches!(e, JournalEntry::Step { .. }))
                .count();
            assert_eq!(steps_before + steps_after, published.len());
        }
        // Finished episodes keep their journaled stamps.
        let resumed = SimNode::resume(p, rep, journal.clone()).unwrap();
        assert_eq!(resumed.stamps, [Some(1000), Some(1001)]);
        assert_eq!(resumed.node.position(), None);
    }
}
