//! The planner process's pump: it moves tables, states and interactions from
//! iceoryx2 into a [`PlannerNode`] and the node's decisions back out as
//! commands. Every rule (which table counts, when to command, what a
//! collision means) is the node's.

use anyhow::Result;
use ipc_ports::spin::{DueMessage, PollPolicy};
use ipc_ports::{
    Heartbeat, Inbox, Ports, TimingLog, WAKE_TIMEOUT, connect_late_joiners, hand_over,
    sleep_until_woken,
};
use ipc_types::{
    Command, Interaction, MessageHeader, ProcessRole, RobotState, Topic, ValidationError,
    monotonic_now_ns,
};

use crate::{Planner, PlannerNode, TableTaken};

/// Logs a refused message, except a stale one: an earlier episode or step is
/// what a late joiner's history brings, not a fault.
fn refused(what: &str, e: &ValidationError) {
    if !matches!(e, ValidationError::Stale { .. }) {
        tracing::warn!("ignoring {what}: {e}");
    }
}

/// Serves `planner` for a repertoire of `gaits` gaits until `keep_going` says
/// stop. Returns the per-step timestamps (table received, command sent).
///
/// With `poll`, the planner polls for the next table from shortly before it
/// is predicted to arrive (one gait execution after its command) instead of
/// being woken by the learner.
pub fn serve(
    ports: &Ports,
    planner: &Planner,
    gaits: usize,
    poll: Option<PollPolicy>,
    mut keep_going: impl FnMut() -> bool,
) -> Result<TimingLog> {
    let mut timings = TimingLog::default();
    let mut table_received = 0u64;
    let robot = ports.names().robot_id();
    let mut node = PlannerNode::new(robot, gaits)?;
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let interactions = ports.subscriber::<Interaction>(Topic::Interaction)?;
    let tables = ports.table_subscriber()?;
    let commands = ports.publisher::<Command>(Topic::Command)?;
    let wake_simulator = ports.waker(Inbox::Simulator)?;
    let inbox = ports.inbox(Inbox::Planner)?;
    // A heartbeat after every command: how far this planner has caught up
    // (a supervisor swapping planners waits for it).
    let mut health = Heartbeat::new(ports, ProcessRole::Planner)?;
    let mut sequence = 0u64;
    // The next table, due one gait execution after each command.
    let mut next_table = DueMessage::new(poll);

    while keep_going() {
        let polled = next_table.wait(&inbox, || Ok(tables.has_samples()?))?;
        if !polled && !sleep_until_woken(&inbox, WAKE_TIMEOUT)? {
            connect_late_joiners(&[&commands, health.publisher()])?;
        }
        // Tables first: a table for step s + 1 is published only after the
        // interaction of step s, which follows the state of step s + 1, so
        // once a table is read, the state and interaction it depends on are
        // already there to be read next.
        while let Some(sample) = tables.receive()? {
            let received = monotonic_now_ns();
            match node.on_table(sample.user_header(), sample.payload()) {
                Ok(TableTaken::NewStep) => {
                    table_received = received;
                    next_table.arrived(received);
                }
                Ok(TableTaken::SameStep | TableTaken::Older) => {}
                Err(e) => refused("a prediction table", &e),
            }
        }
        while let Some(sample) = states.receive()? {
            if let Err(e) = node.on_state(sample.payload()) {
                refused("a state", &e);
            }
        }
        while let Some(sample) = interactions.receive()? {
            if let Err(e) = node.on_interaction(sample.payload()) {
                refused("an interaction", &e);
            }
        }
        let decision = match node.decide(planner) {
            Ok(Some(d)) => d,
            Ok(None) => continue,
            Err(e) => {
                tracing::warn!("cannot choose a gait: {e}");
                continue;
            }
        };
        let mut m = commands.loan_uninit()?.write_payload(Command {
            header: MessageHeader::new(robot, decision.episode, decision.step, sequence),
            gait: decision.gait,
            reserved: 0,
        });
        sequence += 1;
        m.payload_mut().header.stamp_now();
        // The send stamp, not the time after the hand-over: the simulator
        // may take this CPU for a whole gait execution before this process
        // runs again.
        let sent = m.payload().header.timestamp_ns;
        m.send()?;
        hand_over(&wake_simulator)?;
        timings.record(decision.episode, decision.step, table_received, sent);
        next_table.sent(sent);
        health.beat(decision.episode, decision.step)?;
    }
    Ok(timings)
}
