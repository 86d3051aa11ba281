//! The learner process's pump: it moves states and interactions from
//! iceoryx2 into a [`LearnerNode`] and, when the node says a table is due,
//! writes the learner's predictions straight into shared memory. Every rule
//! (which interaction is learned when, what an episode boundary does) is the
//! node's.

use anyhow::Result;
use ipc_ports::spin::{DueMessage, PollPolicy};
use ipc_ports::{
    Heartbeat, INTERACTION_HISTORY, Inbox, Ports, TimingLog, WAKE_TIMEOUT, connect_late_joiners,
    hand_over, sleep_until_woken,
};
use ipc_types::{
    GaitPrediction, Interaction as InteractionMessage, MessageHeader, PredictionTableHeader,
    ProcessRole, RobotState, Topic, ValidationError, monotonic_now_ns,
};

use crate::Learner;
use crate::node::{Learned, LearnerNode};

/// Serves `learner` on `ports` until `keep_going` says stop (checked after
/// every wake-up or timeout). Returns the per-step timestamps (interaction
/// received, table sent) of the steps learned one at a time.
///
/// With `poll`, the learner polls for the next interaction from shortly
/// before it is predicted to arrive (one gait execution after its table,
/// [`DueMessage`]) instead of being woken: for a learner on a CPU of
/// its own, where a wake-up costs more than the whole hop.
pub fn serve(
    ports: &Ports,
    learner: &mut dyn Learner,
    poll: Option<PollPolicy>,
    mut keep_going: impl FnMut() -> bool,
) -> Result<TimingLog> {
    let mut timings = TimingLog::default();
    let robot = ports.names().robot_id();
    let gaits = learner.predictions().len();
    let gait_count = u32::try_from(gaits)?;
    let mut node = LearnerNode::new(robot, gait_count, INTERACTION_HISTORY);
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let interactions = ports.subscriber::<InteractionMessage>(Topic::Interaction)?;
    let tables = ports.table_publisher(gaits)?;
    let wake_planner = ports.waker(Inbox::Planner)?;
    let inbox = ports.inbox(Inbox::Learner)?;
    // A heartbeat after every table: how far this learner has caught up
    // (a supervisor swapping learners waits for it).
    let mut health = Heartbeat::new(ports, ProcessRole::Learner)?;
    let mut sequence = 0u64;

    let mut publish = |learner: &dyn Learner, episode: u64, step: u32| -> Result<u64> {
        let table = learner.predictions();
        let sample = tables.loan_slice_uninit(gaits)?;
        let mut sample = sample.write_from_fn(|i| GaitPrediction {
            mean_dx: table.mean[i][0],
            mean_dy: table.mean[i][1],
            var_dx: table.variance[i][0],
            var_dy: table.variance[i][1],
            turn: table.turn[i],
        });
        let header = sample.user_header_mut();
        *header = PredictionTableHeader {
            header: MessageHeader::new(robot, episode, step, sequence),
            gait_count,
            mixture_weight_count: 0,
        };
        sequence += 1;
        header.header.stamp_now();
        let sent = header.header.timestamp_ns;
        sample.send()?;
        Ok(sent)
    };

    // The next interaction, due one gait execution after each table.
    let mut next_interaction = DueMessage::new(poll);

    while keep_going() {
        let woken = next_interaction.wait(&inbox, || Ok(interactions.has_samples()?))?;
        if !woken && !sleep_until_woken(&inbox, WAKE_TIMEOUT)? {
            connect_late_joiners(&[&tables, health.publisher()])?;
        }
        while let Some(sample) = states.receive()? {
            match node.on_state(sample.payload(), learner) {
                Ok(()) | Err(ValidationError::Stale { .. }) => {}
                Err(e) => tracing::warn!("ignoring a state: {e}"),
            }
        }
        while let Some(sample) = interactions.receive()? {
            node.on_interaction(sample.payload(), monotonic_now_ns());
        }
        // The table is published once per wake-up, for the latest step: a
        // (re)started learner replays the episode from the interaction
        // service's history and publishes only where it caught up to.
        let Some(due) = node.step(learner) else {
            continue;
        };
        let sent = publish(learner, due.episode, due.step)?;
        // The planner first; the simulator is not woken: it takes the
        // table (for its prediction error) when the command wakes it.
        hand_over(&wake_planner)?;
        // Latency only for steps learned one at a time (not replays).
        match due.learned {
            [
                Learned {
                    episode,
                    step,
                    received_ns,
                },
            ] => {
                timings.record(*episode, *step, *received_ns, sent);
                next_interaction.arrived(*received_ns);
            }
            [] => {}
            // A replay: its intervals are not a gait's.
            _ => next_interaction.reset(),
        }
        next_interaction.sent(sent);
        health.beat(due.episode, due.step)?;
    }
    Ok(timings)
}
