//! `sim-proc serve`: the world of one robot in the live pipeline. It places
//! the robot at each episode's start, publishes its state, executes every
//! command it receives (through [`MazeWorld`], the same code as the
//! in-process experiment), publishes the interaction and the new state,
//! uploads each finished episode to the archive (through the spool, see
//! [`crate::uploads`]), and writes the episodes' records when the run is over.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use dynamics::{Repertoire, RepertoireId};
use ipc_ports::spin::spin_until;
use ipc_ports::{Inbox, Ports, TimingLog, connect_late_joiners, hand_over, sleep_until_woken};
use ipc_types::{
    Command, Expected, GaitPrediction, Interaction, MessageHeader, RobotState, ServiceNames, Topic,
    monotonic_now_ns,
};
use maze::{Maze, Pose};

use crate::environment::Environment;
use crate::uploads::{UploadConfig, UploadWorker};
use crate::world::{EpisodeRecord, MazeWorld};

/// Longest sleep between checks of the inbox.
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

/// What one live run is.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// The repertoire file.
    pub repertoire: PathBuf,
    /// The environment the robot is in.
    pub environment: Environment,
    /// The episodes' start poses, in order.
    pub starts: Vec<Pose>,
    /// Perturbation seed of each episode.
    pub episode_seeds: Vec<u64>,
    /// Step budget per episode.
    pub max_steps: usize,
    /// Robot radius for collisions.
    pub robot_radius: f64,
    /// Which robot and namespace.
    pub names: ServiceNames,
    /// Where to write the records when done.
    pub results: PathBuf,
    /// How long to wait for the learner and planner at start.
    pub startup_timeout: Duration,
    /// How long a step may wait for its command before the run fails.
    pub command_timeout: Duration,
    /// Where to write the per-step timestamps (interaction sent, next
    /// command received), if anywhere.
    pub timings: Option<PathBuf>,
    /// How to upload the episodes to the archive; `None`: keep them local.
    pub upload: Option<UploadConfig>,
    /// Poll for each command (it follows the interaction within the
    /// learner's and planner's computation) for at most this long before
    /// sleeping: for a simulator with a CPU of its own.
    pub command_poll: Option<Duration>,
}

/// Runs the episodes; returns their records (also written to `results`).
pub fn serve(config: &ServeConfig) -> Result<Vec<EpisodeRecord>> {
    let repertoire = Repertoire::load(&config.repertoire)?;
    let gait_count = u32::try_from(repertoire.len()).context("repertoire too large")?;
    let robot = config.names.robot_id();
    let ports = Ports::new(config.names.clone())?;
    let states = ports.publisher::<RobotState>(Topic::RobotState)?;
    let interactions = ports.publisher::<Interaction>(Topic::Interaction)?;
    let commands = ports.subscriber::<Command>(Topic::Command)?;
    let tables = ports.table_subscriber()?;
    let wake_learner = ports.waker(Inbox::Learner)?;
    let wake_planner = ports.waker(Inbox::Planner)?;
    let inbox = ports.inbox(Inbox::Simulator)?;
    let uploads = match &config.upload {
        Some(u) => Some(UploadWorker::start(
            config.names.clone(),
            u.clone(),
            RepertoireId::of(&repertoire),
        )?),
        None => None,
    };
    // The learner and the planner both listen to states and interactions.
    ports.wait_for_subscribers::<RobotState>(Topic::RobotState, 2, config.startup_timeout)?;
    ports.wait_for_subscribers::<Interaction>(Topic::Interaction, 2, config.startup_timeout)?;
    let mut sequence = 0u64;
    let mut header = |episode: u64, step: u32| {
        sequence += 1;
        MessageHeader::new(robot, episode, step, sequence - 1)
    };

    let mut records = Vec::with_capacity(config.starts.len());
    let mut timings = TimingLog::default();
    let mut table_entries: Vec<GaitPrediction> = Vec::with_capacity(repertoire.len());
    // SIGTERM or SIGINT (the supervisor stopping the run, or dying): finish
    // with what has been done, records and spool intact.
    let mut stopped = false;
    for (i, (&start, &seed)) in config.starts.iter().zip(&config.episode_seeds).enumerate() {
        if stopped {
            break;
        }
        let episode = i as u64;
        let mut world = MazeWorld::new(
            Maze::paper(),
            config.robot_radius,
            config.environment,
            &repertoire,
            start,
            config.max_steps,
            seed,
        )?;
        let mut step = 0u32;
        let send_state = |h: MessageHeader, pose: Pose| -> Result<()> {
            let mut m = states.loan_uninit()?.write_payload(RobotState {
                header: h,
                x: pose.x,
                y: pose.y,
                theta: pose.theta,
            });
            m.payload_mut().header.stamp_now();
            m.send()?;
            Ok(())
        };
        send_state(header(episode, step), world.pose())?;
        wake_learner.notify()?;
        wake_planner.notify()?;

        // The table the planner chose from, for the prediction error.
        let mut table: Option<u32> = None;
        // When the last interaction was sent, for the loop latency.
        let mut interaction_sent: Option<u64> = None;
        let mut waiting_since = Instant::now();
        // A command is due: the state (or interaction) just went out.
        let mut command_due = true;
        while !world.is_finished() {
            let polled = match config.command_poll {
                Some(budget) if command_due => spin_until(budget, || Ok(commands.has_samples()?))?,
                _ => false,
            };
            command_due = false;
            if !polled && !sleep_until_woken(&inbox, WAKE_TIMEOUT)? {
                connect_late_joiners(&[&states, &interactions])?;
            }
            if ports.stop_requested() {
                eprintln!("sim-proc: asked to stop at episode {episode} step {step}");
                stopped = true;
                break;
            }
            let expected = Expected {
                robot_id: robot,
                episode,
                min_step: step,
                gait_count,
            };
            while let Some(sample) = tables.receive()? {
                let h = sample.user_header();
                if h.header.episode == episode
                    && h.header.step == step
                    && h.validate(sample.payload(), &expected).is_ok()
                {
                    // One buffer for the whole run: no allocation per step.
                    table_entries.clear();
                    table_entries.extend_from_slice(sample.payload());
                    table = Some(step);
                }
            }
            let mut command = None;
            while let Some(sample) = commands.receive()? {
                let received = monotonic_now_ns();
                let c = *sample.payload();
                match c.validate(&expected) {
                    Ok(()) if c.header.episode == episode && c.header.step == step => {
                        if let (Some(sent), true) = (interaction_sent.take(), step > 0) {
                            timings.record(episode, step - 1, sent, received);
                        }
                        command = Some(c)
                    }
                    Ok(()) => eprintln!(
                        "sim-proc: ignoring a command for episode {} step {} (at {episode}/{step})",
                        c.header.episode, c.header.step
                    ),
                    Err(e) => eprintln!("sim-proc: ignoring a command: {e}"),
                }
            }
            let Some(c) = command else {
                if waiting_since.elapsed() > config.command_timeout {
                    bail!(
                        "no command for episode {episode} step {step} in {:?}: is the planner running?",
                        config.command_timeout
                    );
                }
                continue;
            };
            let gait = c.gait as usize;
            let predicted = match table {
                Some(s) if s == step => [table_entries[gait].mean_dx, table_entries[gait].mean_dy],
                _ => [f64::NAN; 2],
            };
            let done = world.step(gait, predicted)?;
            let e = &done.execution;
            let executed = step;
            step += 1;
            // The next state goes out before the interaction: the learner's
            // table for the next step follows the interaction, and the
            // planner, woken by that table, must find the state there.
            if !world.is_finished() {
                send_state(header(episode, step), world.pose())?;
            }
            let mut m = interactions.loan_uninit()?.write_payload(Interaction {
                header: header(episode, executed),
                dx: e.displacement[0],
                dy: e.displacement[1],
                yaw_change: e.yaw_change,
                path_turn: done.turn,
                gait: c.gait,
                collided: u8::from(done.outcome.collided()),
                reserved: [0; 3],
            });
            m.payload_mut().header.stamp_now();
            interaction_sent = Some(m.payload().header.timestamp_ns);
            m.send()?;
            // Only the learner is woken: the planner waits for its table,
            // so waking it here would be one context switch more per step
            // on the loop's critical path.
            hand_over(&wake_learner)?;
            waiting_since = Instant::now();
            command_due = true;
        }
        let record = world.into_record();
        // An upload fault must not stop the robot: the episode is still in
        // the records, and the fault is reported when the run ends.
        if let Some(u) = &uploads
            && let Err(e) = u.finish_episode(episode, record.clone())
        {
            eprintln!("sim-proc: episode {episode} not handed to the upload thread: {e:#}");
        }
        records.push(record);
    }
    // The run's results first: waiting for the archive may take a while,
    // and an upload fault must not lose them.
    crate::world::save_records(&records, &config.results)?;
    if let Some(path) = &config.timings {
        timings.write(path, ["interaction_sent_ns", "next_command_received_ns"])?;
    }
    if let Some(u) = uploads {
        // Stopped: no waiting for the archive; the spool keeps the rest.
        u.finish(stopped)
            .context("uploading the episodes to the archive")?;
    }
    if stopped {
        bail!(
            "stopped by a signal after {} episode(s); records saved",
            records.len()
        );
    }
    Ok(records)
}
