//! The planner process's loop: once it holds the robot's state and the
//! prediction table of the same step, it chooses a gait (Eq. 56, along each
//! gait's predicted arc, never repeating a gait seen to collide from the same
//! pose) and commands it.

use std::time::Duration;

use anyhow::Result;
use ipc_ports::spin::{DueMessage, PollPolicy};
use ipc_ports::{
    Heartbeat, Inbox, Ports, TimingLog, connect_late_joiners, hand_over, sleep_until_woken,
};
use ipc_types::{
    Command, Expected, Interaction, MessageHeader, ProcessRole, RobotState, Topic, monotonic_now_ns,
};
use maze::Pose;

use crate::{Hints, Planner};

/// Longest sleep between checks of the inbox.
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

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
    let gait_count = u32::try_from(gaits)?;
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
    let mut state: Option<(u64, u32, Pose)> = None;
    let mut table_step: Option<(u64, u32)> = None;
    let mut means = vec![[0.0; 2]; gaits];
    let mut turns = vec![0.0; gaits];
    let mut collided_here: Vec<usize> = Vec::new();
    let mut commanded: Option<(u64, u32)> = None;

    // The next table, due one gait execution after each command.
    let mut next_table = DueMessage::new(poll);

    while keep_going() {
        let polled = next_table.wait(&inbox, || Ok(tables.has_samples()?))?;
        if !polled && !sleep_until_woken(&inbox, WAKE_TIMEOUT)? {
            connect_late_joiners(&[&commands, health.publisher()])?;
        }
        let episode = state.map_or(0, |s| s.0);
        let expected = |min_step| Expected {
            robot_id: robot,
            episode,
            min_step,
            gait_count,
        };
        // Tables first: a table for step s + 1 is published only after the
        // interaction of step s, which follows the state of step s + 1, so
        // once a table is read, the state and interaction it depends on are
        // already there to be read next.
        while let Some(sample) = tables.receive()? {
            let received = monotonic_now_ns();
            let header = sample.user_header();
            match header.validate(sample.payload(), &expected(0)) {
                // A table older than the one held (a swapped-in learner's
                // first tables) must not replace it.
                Ok(())
                    if table_step
                        .is_some_and(|t| (header.header.episode, header.header.step) < t) => {}
                Ok(()) => {
                    for (i, entry) in sample.payload().iter().enumerate() {
                        means[i] = [entry.mean_dx, entry.mean_dy];
                        turns[i] = entry.turn;
                    }
                    let step = Some((header.header.episode, header.header.step));
                    if step != table_step {
                        table_received = received;
                        next_table.arrived(received);
                    }
                    table_step = step;
                }
                Err(e) => eprintln!("planner-proc: ignoring a prediction table: {e}"),
            }
        }
        while let Some(sample) = states.receive()? {
            let s = *sample.payload();
            match s.validate(&expected(0)) {
                Ok(()) => {
                    if s.header.episode != episode || state.is_none() {
                        collided_here.clear();
                    }
                    state = Some((
                        s.header.episode,
                        s.header.step,
                        Pose::new(s.x, s.y, s.theta),
                    ));
                }
                Err(e) => eprintln!("planner-proc: ignoring a state: {e}"),
            }
        }
        while let Some(sample) = interactions.receive()? {
            let m = *sample.payload();
            match (m.validate(&expected(0)), m.collided()) {
                (Ok(()), Some(collided)) if state.is_some_and(|s| s.0 == m.header.episode) => {
                    if collided {
                        collided_here.push(m.gait as usize);
                    } else {
                        collided_here.clear();
                    }
                }
                (Ok(()), _) => {}
                (Err(e), _) => eprintln!("planner-proc: ignoring an interaction: {e}"),
            }
        }
        let Some((episode, step, pose)) = state else {
            continue;
        };
        if table_step != Some((episode, step)) || commanded == Some((episode, step)) {
            continue;
        }
        let choice = match planner.choose_with(
            pose,
            &means,
            &Hints {
                turns: Some(&turns),
                known_collisions: &collided_here,
            },
        ) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("planner-proc: cannot choose at episode {episode} step {step}: {e}");
                continue;
            }
        };
        let mut m = commands.loan_uninit()?.write_payload(Command {
            header: MessageHeader::new(robot, episode, step, sequence),
            gait: u32::try_from(choice.gait)?,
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
        commanded = Some((episode, step));
        timings.record(episode, step, table_received, sent);
        next_table.sent(sent);
        health.beat(episode, step)?;
    }
    Ok(timings)
}
