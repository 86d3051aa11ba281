//! The learner process as plain state fed plain messages: [`LearnerNode`]
//! takes robot states and interactions as they arrive, feeds the learner the
//! interactions of the current episode in step order, and says when a new
//! prediction table is due and for which step. [`crate::serve`] only moves
//! messages between it and iceoryx2, so every rule here is tested without
//! IPC.

use ipc_types::{Expected, Interaction as InteractionMessage, RobotState, ValidationError};

use crate::{Interaction, Learner};

/// One interaction learned, for the latency log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Learned {
    /// Its episode.
    pub episode: u64,
    /// Its step.
    pub step: u32,
    /// When it was received (CLOCK_MONOTONIC, ns).
    pub received_ns: u64,
}

/// A prediction table is due: the learner's predictions are now those for
/// `step` of `episode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TableDue<'a> {
    /// The episode.
    pub episode: u64,
    /// The step the table is for (the next interaction expected).
    pub step: u32,
    /// What was learned since the last table: one interaction in a running
    /// episode, several when catching up, none at an episode's start.
    pub learned: &'a [Learned],
}

/// One robot's learner between messages.
#[derive(Clone, Debug)]
pub struct LearnerNode {
    robot: u32,
    gait_count: u32,
    /// Interactions kept while they wait for their turn: at most this many.
    capacity: usize,
    /// The episode being learned and the next step expected of it.
    current: Option<(u64, u32)>,
    /// Interactions received, waiting for their turn (or their state).
    pending: Vec<(InteractionMessage, u64)>,
    /// Scratch for the ones kept after a pass (no allocation per step).
    keep: Vec<(InteractionMessage, u64)>,
    learned: Vec<Learned>,
    /// Whether the predictions changed since the last table.
    dirty: bool,
}

impl LearnerNode {
    /// A node for `robot` over a repertoire of `gait_count` gaits, keeping at
    /// most `capacity` early interactions (the interaction service's
    /// history: a replay never brings more).
    pub fn new(robot: u32, gait_count: u32, capacity: usize) -> Self {
        Self {
            robot,
            gait_count,
            capacity,
            current: None,
            pending: Vec::with_capacity(capacity),
            keep: Vec::with_capacity(capacity),
            learned: Vec::with_capacity(capacity),
            dirty: false,
        }
    }

    /// The episode being learned and the next step expected of it.
    pub fn current(&self) -> Option<(u64, u32)> {
        self.current
    }

    /// Takes the robot's state. The state of a later episode starts it: the
    /// learner forgets the last one. Joining mid-episode (a restart or a
    /// swap) starts it the same way; the interactions of its earlier steps
    /// then come from the service's history.
    /// Returns whether the state started an episode at its first step
    /// (where a mixture learner may take a newer adaptation system; one
    /// joining mid-episode does not).
    pub fn on_state(
        &mut self,
        state: &RobotState,
        learner: &mut dyn Learner,
    ) -> Result<bool, ValidationError> {
        state.validate(&Expected {
            robot_id: self.robot,
            episode: self.current.map_or(0, |c| c.0),
            min_step: 0,
            gait_count: self.gait_count,
        })?;
        if self
            .current
            .is_none_or(|(episode, _)| state.header.episode > episode)
        {
            learner.reset();
            self.current = Some((state.header.episode, 0));
            self.dirty = true;
            if state.header.step > 0 {
                tracing::info!(
                    "joining episode {} at step {}: replaying its interactions",
                    state.header.episode,
                    state.header.step
                );
            }
            // Only an episode's first step may change the mixture: a learner
            // joining mid-episode keeps the system it has.
            return Ok(state.header.step == 0);
        }
        Ok(false)
    }

    /// Says the learner changed under the node (a newer adaptation system
    /// taken at an episode's start): a table is due even if nothing was
    /// learned.
    pub fn learner_replaced(&mut self) {
        self.dirty = true;
    }

    /// Queues an interaction received at `received_ns`; [`LearnerNode::step`]
    /// learns it in its turn. Interactions can arrive before the state that
    /// says which episode is current (history comes service by service).
    pub fn on_interaction(&mut self, interaction: &InteractionMessage, received_ns: u64) {
        self.pending.push((*interaction, received_ns));
    }

    /// Learns every queued interaction whose turn has come, in step order,
    /// and says whether a table is due. Stale ones (already learned, or of an
    /// earlier episode) are dropped; invalid ones are logged and dropped;
    /// later ones wait.
    pub fn step(&mut self, learner: &mut dyn Learner) -> Option<TableDue<'_>> {
        self.learned.clear();
        self.pending
            .sort_by_key(|(m, _)| (m.header.episode, m.header.step));
        self.keep.clear();
        for (m, received_ns) in self.pending.drain(..) {
            let Some((episode, next)) = self.current else {
                self.keep.push((m, received_ns));
                continue;
            };
            let expected = Expected {
                robot_id: self.robot,
                episode,
                min_step: next,
                gait_count: self.gait_count,
            };
            match m.validate(&expected) {
                Err(ValidationError::Stale { .. }) => continue,
                Err(e) => {
                    tracing::warn!("ignoring an interaction: {e}");
                    continue;
                }
                Ok(()) => {}
            }
            if m.header.episode != episode || m.header.step != next {
                self.keep.push((m, received_ns)); // a later one: its turn comes
                continue;
            }
            let interaction = Interaction::with_arc(
                m.gait as usize,
                [m.dx, m.dy],
                dynamics::ArcParams::new(m.arc_v, m.arc_omega, m.arc_phi),
            );
            if let Err(e) = learner.observe(&interaction) {
                // Refused: logged, and the step counts as taken, so the
                // episode goes on with the table as it was.
                tracing::warn!("could not learn step {next}: {e}");
            }
            self.current = Some((episode, next + 1));
            self.learned.push(Learned {
                episode,
                step: next,
                received_ns,
            });
            self.dirty = true;
        }
        std::mem::swap(&mut self.pending, &mut self.keep);
        // Bounded: what waits is at most one replay's worth.
        self.pending.truncate(self.capacity);
        let (episode, step) = self.current?;
        if !std::mem::take(&mut self.dirty) {
            return None;
        }
        Some(TableDue {
            episode,
            step,
            learned: &self.learned,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LearnError, PredictionTable};
    use ipc_types::MessageHeader;

    const ROBOT: u32 = 1;
    const GAITS: u32 = 4;

    /// A learner that records what it is fed.
    #[derive(Default)]
    struct Recorder {
        seen: Vec<usize>,
        resets: usize,
        table: Option<PredictionTable>,
    }

    impl Learner for Recorder {
        fn name(&self) -> &'static str {
            "recorder"
        }
        fn reset(&mut self) {
            self.resets += 1;
            self.seen.clear();
        }
        fn observe(&mut self, i: &Interaction) -> Result<(), LearnError> {
            self.seen.push(i.gait);
            Ok(())
        }
        fn predictions(&self) -> &PredictionTable {
            self.table.as_ref().unwrap()
        }
        fn observations(&self) -> usize {
            self.seen.len()
        }
    }

    fn state(episode: u64, step: u32) -> RobotState {
        RobotState {
            header: MessageHeader::new(ROBOT, episode, step, 0),
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        }
    }

    /// The interaction of `step` in `episode`, with gait `step % GAITS`.
    fn interaction(episode: u64, step: u32) -> InteractionMessage {
        InteractionMessage {
            header: MessageHeader::new(ROBOT, episode, step, 0),
            dx: 0.1,
            dy: 0.0,
            yaw_change: 0.0,
            arc_v: 0.025,
            arc_omega: 0.0,
            arc_phi: 0.0,
            gait: step % GAITS,
            collided: 0,
            reserved: [0; 3],
        }
    }

    fn node() -> LearnerNode {
        LearnerNode::new(ROBOT, GAITS, 128)
    }

    fn due(node: &mut LearnerNode, learner: &mut Recorder) -> Option<(u64, u32, usize)> {
        node.step(learner)
            .map(|t| (t.episode, t.step, t.learned.len()))
    }

    #[test]
    fn a_running_episode_learns_each_step_and_publishes_its_table() {
        let (mut n, mut l) = (node(), Recorder::default());
        n.on_state(&state(0, 0), &mut l).unwrap();
        assert_eq!(due(&mut n, &mut l), Some((0, 0, 0)), "the prior's table");
        assert_eq!(due(&mut n, &mut l), None, "nothing new");
        for step in 0..3 {
            n.on_interaction(&interaction(0, step), 10);
            assert_eq!(due(&mut n, &mut l), Some((0, step + 1, 1)));
        }
        assert_eq!(l.seen, [0, 1, 2]);
    }

    #[test]
    fn interactions_that_arrive_before_their_state_wait_for_it() {
        let (mut n, mut l) = (node(), Recorder::default());
        // A restarted learner: the history of interactions is delivered
        // before the state, out of order.
        for step in [2, 0, 1] {
            n.on_interaction(&interaction(0, step), 10);
        }
        assert_eq!(due(&mut n, &mut l), None, "no episode yet");
        assert!(l.seen.is_empty());
        n.on_state(&state(0, 3), &mut l).unwrap();
        // Catching up: all three learned in order, one table for step 3.
        assert_eq!(due(&mut n, &mut l), Some((0, 3, 3)));
        assert_eq!(l.seen, [0, 1, 2]);
    }

    #[test]
    fn a_gap_waits_for_the_missing_step() {
        let (mut n, mut l) = (node(), Recorder::default());
        n.on_state(&state(0, 0), &mut l).unwrap();
        n.step(&mut l);
        n.on_interaction(&interaction(0, 1), 10);
        assert_eq!(due(&mut n, &mut l), None, "step 0 is missing");
        n.on_interaction(&interaction(0, 0), 10);
        assert_eq!(due(&mut n, &mut l), Some((0, 2, 2)));
        assert_eq!(l.seen, [0, 1]);
    }

    #[test]
    fn a_repeated_or_stale_interaction_is_not_learned_twice() {
        let (mut n, mut l) = (node(), Recorder::default());
        n.on_state(&state(0, 0), &mut l).unwrap();
        n.on_interaction(&interaction(0, 0), 10);
        n.step(&mut l);
        // A restarted simulator republishes step 0.
        n.on_interaction(&interaction(0, 0), 20);
        assert_eq!(due(&mut n, &mut l), None);
        assert_eq!(l.seen, [0]);
    }

    #[test]
    fn an_episode_boundary_resets_the_learner() {
        let (mut n, mut l) = (node(), Recorder::default());
        n.on_state(&state(0, 0), &mut l).unwrap();
        n.on_interaction(&interaction(0, 0), 10);
        n.step(&mut l);
        n.on_state(&state(1, 0), &mut l).unwrap();
        assert_eq!(l.resets, 2);
        assert!(l.seen.is_empty());
        assert_eq!(due(&mut n, &mut l), Some((1, 0, 0)));
        // A late interaction of the old episode is stale.
        n.on_interaction(&interaction(0, 1), 10);
        assert_eq!(due(&mut n, &mut l), None);
        // A state of an earlier episode is refused and changes nothing.
        assert!(matches!(
            n.on_state(&state(0, 5), &mut l),
            Err(ValidationError::Stale { .. })
        ));
        assert_eq!(n.current(), Some((1, 0)));
    }

    #[test]
    fn an_invalid_interaction_is_dropped() {
        let (mut n, mut l) = (node(), Recorder::default());
        n.on_state(&state(0, 0), &mut l).unwrap();
        n.step(&mut l);
        let mut bad = interaction(0, 0);
        bad.gait = GAITS;
        n.on_interaction(&bad, 10);
        let mut other = interaction(0, 0);
        other.header.robot_id = ROBOT + 1;
        n.on_interaction(&other, 10);
        assert_eq!(due(&mut n, &mut l), None);
        assert!(l.seen.is_empty());
    }
}
