//! The rules by which the simulator takes the commands of one wake-up, as
//! plain state so that they are tested without IPC (the serve loop only
//! hands it what the command service delivered):
//!
//! - **One step per wake-up.** Of the commands waiting, the first the node
//!   takes is executed; the rest are drained and dropped (they are for the
//!   step just executed, so stale, or duplicates).
//! - **A command waits for its step's table, a bounded while.** The table
//!   gives the step's record its prediction; it comes before the command,
//!   except to a simulator that just resumed, when both come from the
//!   services' history in either order. A command for the current step
//!   whose table has not arrived is held for up to `table_wait` from its
//!   arrival, then executed without it.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use ipc_types::{Command, ValidationError};

use crate::node::{CommandRefused, Executed, SimNode};

/// A command as the serve loop received it.
#[derive(Clone, Copy, Debug)]
pub struct Received {
    /// The command.
    pub command: Command,
    /// When it was received (monotonic ns, for the loop latency).
    pub received_ns: u64,
    /// When it was received, for the table wait.
    pub since: Instant,
}

/// The step one wake-up executed.
#[derive(Debug)]
pub struct Taken {
    /// What the node executed.
    pub done: Executed,
    /// When its command was received (monotonic ns).
    pub received_ns: u64,
}

/// The commands' intake across wake-ups: the command held for its table.
#[derive(Debug)]
pub struct CommandIntake {
    table_wait: Duration,
    held: Option<Received>,
}

impl CommandIntake {
    /// An intake that holds a command at most `table_wait` for its table.
    pub fn new(table_wait: Duration) -> Self {
        Self {
            table_wait,
            held: None,
        }
    }

    /// One wake-up at `now`: offers the held command, then every command
    /// `next` yields (until `None`), to `node`, and executes at most one.
    /// A refused command is logged and dropped (a stale one silently); an
    /// error of the world (the robot's simulation) is returned.
    pub fn take(
        &mut self,
        node: &mut SimNode,
        now: Instant,
        mut next: impl FnMut() -> Result<Option<Received>>,
    ) -> Result<Option<Taken>> {
        let mut taken = None;
        let mut waiting = self.held.take();
        loop {
            let received = match waiting.take() {
                Some(r) => r,
                None => match next()? {
                    Some(r) => r,
                    None => break,
                },
            };
            if taken.is_some() {
                continue; // one step per wake-up: the rest is for later steps
            }
            if node.awaits_table(&received.command)
                && now.saturating_duration_since(received.since) < self.table_wait
            {
                self.held = Some(received);
                continue;
            }
            let command = received.command;
            match node.on_command(&command) {
                Ok(done) => {
                    taken = Some(Taken {
                        done,
                        received_ns: received.received_ns,
                    })
                }
                Err(CommandRefused::Invalid(ValidationError::Stale { .. })) => {}
                Err(CommandRefused::World(e)) => {
                    return Err(e).context(format!(
                        "executing the command of episode {} step {}",
                        command.header.episode, command.header.step
                    ));
                }
                Err(e) => tracing::warn!("ignoring a command: {e}"),
            }
        }
        Ok(taken)
    }

    /// Whether a command is held for its table.
    pub fn holds(&self) -> bool {
        self.held.is_some()
    }
}

#[cfg(test)]
mod tests {
    use ipc_types::{GaitPrediction, MessageHeader, PredictionTableHeader};

    use super::*;
    use crate::node::Position;
    use crate::node::fixtures::{ROBOT, command, plan, repertoire};

    const WAIT: Duration = Duration::from_secs(1);

    fn node() -> SimNode {
        let (p, rep) = plan(&repertoire());
        SimNode::new(p, rep).unwrap()
    }

    fn received(at: Position, gait: u32, since: Instant) -> Received {
        Received {
            command: command(at, gait),
            received_ns: 7,
            since,
        }
    }

    /// Offers `commands` in one wake-up at `now`.
    fn wake(
        intake: &mut CommandIntake,
        node: &mut SimNode,
        now: Instant,
        commands: Vec<Received>,
    ) -> Option<Taken> {
        let mut queue = commands.into_iter();
        intake.take(node, now, || Ok(queue.next())).unwrap()
    }

    /// The step record a taken command journaled.
    fn step_record(taken: Taken) -> crate::world::StepRecord {
        let crate::journal::JournalEntry::Step { record, .. } = taken.done.journal else {
            panic!("a step is journaled as a step");
        };
        record
    }

    fn table_of(node: &mut SimNode, at: Position) {
        let entries: Vec<GaitPrediction> = (0..node.gait_count())
            .map(|i| GaitPrediction {
                mean_dx: f64::from(i),
                mean_dy: 0.25,
                var_dx: 0.0,
                var_dy: 0.0,
                turn: 0.0,
            })
            .collect();
        let header = PredictionTableHeader {
            header: MessageHeader::new(ROBOT, at.episode, at.step, 0),
            gait_count: node.gait_count(),
            mixture_weight_count: 0,
            system_version: 0,
            variance: ipc_types::TableVariance::Absent as u32,
            reserved: 0,
        };
        assert!(node.on_table(&header, &entries).unwrap());
    }

    #[test]
    fn one_wake_up_executes_one_step_and_drops_the_rest() {
        let mut node = node();
        let mut intake = CommandIntake::new(WAIT);
        let at = node.position().unwrap();
        table_of(&mut node, at);
        let now = Instant::now();
        // Two commands for this step (a duplicate) and one for the next.
        let mut next_step = received(at, 2, now);
        next_step.command.header.step += 1;
        let taken = wake(
            &mut intake,
            &mut node,
            now,
            vec![received(at, 1, now), received(at, 3, now), next_step],
        )
        .expect("one step executed");
        assert_eq!(taken.received_ns, 7);
        assert_eq!(taken.done.interaction.gait, 1, "the first command's gait");
        let after = node.position().unwrap();
        assert_eq!((after.episode, after.step), (at.episode, at.step + 1));
        assert!(!intake.holds(), "the rest was dropped, not held");
        // Nothing more arrives: the next wake-up executes nothing.
        assert!(wake(&mut intake, &mut node, now, Vec::new()).is_none());
        assert_eq!(node.position(), Some(after));
    }

    #[test]
    fn a_command_waits_for_its_table_then_takes_its_prediction() {
        let mut node = node();
        let mut intake = CommandIntake::new(WAIT);
        let at = node.position().unwrap();
        let arrived = Instant::now();
        assert!(
            wake(
                &mut intake,
                &mut node,
                arrived,
                vec![received(at, 4, arrived)]
            )
            .is_none()
        );
        assert!(intake.holds(), "held for its table");
        assert_eq!(node.position(), Some(at));
        // The table arrives within the wait: the held command goes first.
        table_of(&mut node, at);
        let taken = wake(&mut intake, &mut node, arrived + WAIT / 2, Vec::new()).unwrap();
        let record = step_record(taken);
        assert_eq!(record.predicted, [4.0, 0.25]);
    }

    #[test]
    fn a_command_whose_table_does_not_come_runs_without_it_after_the_wait() {
        let mut node = node();
        let mut intake = CommandIntake::new(WAIT);
        let at = node.position().unwrap();
        let arrived = Instant::now();
        assert!(
            wake(
                &mut intake,
                &mut node,
                arrived,
                vec![received(at, 4, arrived)]
            )
            .is_none()
        );
        let taken = wake(&mut intake, &mut node, arrived + WAIT, Vec::new()).unwrap();
        let record = step_record(taken);
        assert!(record.predicted.iter().all(|p| p.is_nan()), "no prediction");
    }
}
