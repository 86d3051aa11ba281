//! The learner process's loop: it resets its model when an episode starts,
//! learns every interaction of the episode in order, and publishes the
//! prediction table for the next step, written straight into shared memory.

use std::time::Duration;

use anyhow::Result;
use ipc_ports::spin::{DueMessage, PollPolicy};
use ipc_ports::{
    Heartbeat, Inbox, Ports, TimingLog, connect_late_joiners, hand_over, sleep_until_woken,
};
use ipc_types::{
    Expected, GaitPrediction, Interaction as InteractionMessage, MessageHeader,
    PredictionTableHeader, ProcessRole, RobotState, Topic, ValidationError, monotonic_now_ns,
};

use crate::{Interaction, Learner};

/// Longest sleep between checks of the inbox.
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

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
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let interactions = ports.subscriber::<InteractionMessage>(Topic::Interaction)?;
    let tables = ports.table_publisher(gaits)?;
    let wake_planner = ports.waker(Inbox::Planner)?;
    let inbox = ports.inbox(Inbox::Learner)?;
    // A heartbeat after every table: how far this learner has caught up
    // (a supervisor swapping learners waits for it).
    let mut health = Heartbeat::new(ports, ProcessRole::Learner)?;
    let mut sequence = 0u64;
    // The episode being learned and the next interaction expected of it.
    let mut current: Option<(u64, u32)> = None;
    // Buffers reused by every wake-up: no allocation per step.
    let mut pending: Vec<(InteractionMessage, u64)> = Vec::new();
    let mut keep: Vec<(InteractionMessage, u64)> = Vec::new();
    let mut learned: Vec<(u64, u32, u64)> = Vec::new();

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
        // The table is published once per wake-up, for the latest step: a
        // (re)started learner replays the episode from the interaction
        // service's history and publishes only where it caught up to.
        let mut dirty = false;
        learned.clear();
        while let Some(sample) = states.receive()? {
            let s = *sample.payload();
            let expected = Expected {
                robot_id: robot,
                episode: current.map_or(0, |c| c.0),
                min_step: 0,
                gait_count,
            };
            if let Err(e) = s.validate(&expected) {
                eprintln!("learner-proc: ignoring a state: {e}");
                continue;
            }
            let new_episode = current.is_none_or(|(episode, _)| s.header.episode > episode);
            if new_episode {
                // Step 0 starts an episode; a later step means this learner
                // joined mid-episode and catches up from the history.
                learner.reset();
                current = Some((s.header.episode, 0));
                dirty = true;
                if s.header.step > 0 {
                    eprintln!(
                        "learner-proc: joining episode {} at step {}: replaying its interactions",
                        s.header.episode, s.header.step
                    );
                }
            }
        }
        // Interactions can arrive before the state that tells this learner
        // which episode it is in (history is delivered service by service):
        // keep them until their turn.
        while let Some(sample) = interactions.receive()? {
            let received = monotonic_now_ns();
            pending.push((*sample.payload(), received));
        }
        pending.sort_by_key(|(m, _)| (m.header.episode, m.header.step));
        keep.clear();
        for (m, received) in pending.drain(..) {
            let Some((episode, next)) = current else {
                keep.push((m, received));
                continue;
            };
            let expected = Expected {
                robot_id: robot,
                episode,
                min_step: next,
                gait_count,
            };
            match m.validate(&expected) {
                // An earlier episode or step: already learned, or not ours.
                Err(ValidationError::Stale { .. }) => continue,
                Err(e) => {
                    eprintln!("learner-proc: ignoring an interaction: {e}");
                    continue;
                }
                Ok(()) => {}
            }
            if m.header.episode != episode || m.header.step != next {
                keep.push((m, received)); // a later one: wait for its turn
                continue;
            }
            let interaction = Interaction {
                gait: m.gait as usize,
                displacement: [m.dx, m.dy],
                turn: m.path_turn,
            };
            if let Err(e) = learner.observe(&interaction) {
                // A refused observation is logged; the table stays as it was.
                eprintln!("learner-proc: could not learn step {next}: {e}");
            }
            current = Some((episode, next + 1));
            learned.push((episode, next, received));
            dirty = true;
        }
        // Bounded: what is kept is at most the interaction history.
        std::mem::swap(&mut pending, &mut keep);
        pending.truncate(ipc_ports::INTERACTION_HISTORY);
        if let (true, Some((episode, next))) = (dirty, current) {
            let sent = publish(learner, episode, next)?;
            // The planner first; the simulator is not woken: it takes the
            // table (for its prediction error) when the command wakes it.
            hand_over(&wake_planner)?;
            // Latency only for steps learned one at a time (not replays).
            if let [(e, step, received)] = learned[..] {
                timings.record(e, step, received, sent);
                next_interaction.arrived(received);
            } else if learned.len() > 1 {
                next_interaction.reset(); // a replay: its intervals are not a gait's
            }
            next_interaction.sent(sent);
            health.beat(episode, next)?;
        }
    }
    Ok(timings)
}
