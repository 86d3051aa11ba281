//! `sim-proc serve`: the world of one robot in the live pipeline. The pump
//! moves tables and commands from iceoryx2 into a [`SimNode`], journals each
//! executed step ([`crate::journal`]) before it publishes the new state and
//! the interaction, hands each finished episode to the uploads
//! ([`crate::uploads`]), and writes the episodes' records when the run is
//! over. A process started on an existing journal of the same run resumes it
//! at the step it was in.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use dynamics::{Repertoire, RepertoireId};
use ipc_ports::spin::spin_until;
use ipc_ports::{
    FixedPublisher, FixedSubscriber, INTERACTION_HISTORY, Inbox, InboxListener, Ports,
    TableSubscriber, TimingLog, WAKE_TIMEOUT, Waker, connect_late_joiners, hand_over,
    sleep_until_woken,
};
use ipc_types::{
    Command, Interaction, MessageHeader, RobotState, ServiceNames, Topic, ValidationError,
    monotonic_now_ns,
};
use maze::Maze;
use robot::Environment;

use crate::intake::{CommandIntake, Received, Taken};
use crate::journal::{Journal, JournalEntry, JournalHeader};
use crate::node::{Position, RunPlan, SimNode};
use crate::uploads::{UploadConfig, UploadWorker, unix_ms};
use crate::world::EpisodeRecord;

/// How long a command waits for its step's prediction table (see the pump):
/// longer than a learner's idle wake-up, which delivers its history.
pub const TABLE_WAIT: Duration = Duration::from_secs(1);

/// What one live run is.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// The repertoire file.
    pub repertoire: PathBuf,
    /// The environment the robot is in.
    pub environment: Environment,
    /// The episodes' start poses and perturbation seeds, in order.
    pub plan: Vec<(maze::Pose, u64)>,
    /// Step budget per episode.
    pub max_steps: usize,
    /// Robot radius for collisions.
    pub robot_radius: f64,
    /// Which robot and namespace.
    pub names: ServiceNames,
    /// Where to write the records when done.
    pub results: PathBuf,
    /// The run's journal: resumed if it holds this run, else started.
    /// `None`: no journal, a restarted process cannot resume.
    pub journal: Option<PathBuf>,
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

/// The node and journal to start from: the run resumed from its journal, or
/// a new one.
struct Start {
    node: SimNode,
    journal: Option<Journal>,
    /// Finished episodes the uploads must be given (again), with stamps.
    to_upload: Vec<(u64, EpisodeRecord, u64)>,
    /// A step whose interaction may not have gone out.
    republish: Option<Interaction>,
}

fn start(config: &ServeConfig, repertoire: Repertoire, session: Option<u32>) -> Result<Start> {
    let plan = RunPlan {
        robot: config.names.robot_id(),
        maze: Maze::paper(),
        robot_radius: config.robot_radius,
        environment: config.environment,
        episodes: config.plan.clone(),
        max_steps: config.max_steps,
    };
    let header = JournalHeader {
        robot: plan.robot,
        repertoire: RepertoireId::of(&repertoire),
        environment: config.environment,
        plan: config.plan.clone(),
        max_steps: config.max_steps,
        session: session.unwrap_or(0),
    };
    let Some(path) = &config.journal else {
        return Ok(Start {
            node: SimNode::new(plan, repertoire)?,
            journal: None,
            to_upload: Vec::new(),
            republish: None,
        });
    };
    if path.exists() {
        // Checked before the journal is opened for appending (which may
        // drop an incomplete last entry): another run's journal is left as
        // it is.
        let found = Journal::read_header(path)?.unwrap_or_else(|| header.clone());
        if !found.same_run(&header) {
            bail!(
                "{} is the journal of another run (robot, repertoire, environment, episodes or \
                 step budget differ); remove it to start afresh",
                path.display()
            );
        }
        let (journal, _, entries) = Journal::open(path)?;
        let steps = entries.len();
        let resumed = SimNode::resume(plan, repertoire, entries)
            .with_context(|| format!("resuming from {}", path.display()))?;
        let node = resumed.node;
        let mut journal = journal;
        let mut to_upload = Vec::new();
        for (i, stamp) in resumed.stamps.iter().enumerate() {
            let stamp = match stamp {
                Some(s) => *s,
                None => {
                    // Ended, but never handed to the uploads: stamp it now.
                    let s = unix_ms();
                    journal.append(&JournalEntry::Finished {
                        episode: i as u64,
                        recorded_at_ms: s,
                    })?;
                    s
                }
            };
            to_upload.push((i as u64, node.records()[i].clone(), stamp));
        }
        journal.sync()?;
        tracing::info!(
            "resuming the run from {} ({steps} entries): {} episode(s) done, now at {:?}",
            path.display(),
            node.records().len(),
            node.position().map(|p| (p.episode, p.step))
        );
        return Ok(Start {
            node,
            journal: Some(journal),
            to_upload,
            republish: resumed.last_interaction,
        });
    }
    Ok(Start {
        node: SimNode::new(plan, repertoire)?,
        journal: Some(Journal::create(path, &header)?),
        to_upload: Vec::new(),
        republish: None,
    })
}

/// Refuses a step budget the live pipeline cannot replay: a restarted
/// learner or planner catches up from the interaction service's history,
/// which must hold a whole episode. (The in-process experiment has no such
/// limit.)
pub fn check_step_budget(max_steps: usize) -> Result<()> {
    if max_steps > INTERACTION_HISTORY {
        bail!(
            "--max-steps {max_steps} is more than the {INTERACTION_HISTORY} interactions the \
             live pipeline keeps for a restarted learner or planner to catch up; use at most \
             {INTERACTION_HISTORY} (colearn maze has no such limit)"
        );
    }
    Ok(())
}

/// The uploads of the run, if it has any, and its session: a resumed run
/// keeps the session of its journal; a new one takes the configured one,
/// moved past any still in the spool by the uploads, and only then is it
/// journaled.
fn open_uploads(
    config: &ServeConfig,
    repertoire: RepertoireId,
) -> Result<(Option<UploadWorker>, Option<u32>)> {
    let resumed_session = match &config.journal {
        Some(path) => Journal::read_header(path)?.map(|h| h.session),
        None => None,
    };
    let upload = config.upload.clone().map(|mut u| {
        if let Some(s) = resumed_session {
            u.session = s;
            u.resumed = true;
        }
        u
    });
    let uploads = match upload {
        Some(u) => Some(UploadWorker::start(config.names.clone(), u, repertoire)?),
        None => None,
    };
    let session = uploads
        .as_ref()
        .map(UploadWorker::session)
        .or(resumed_session);
    Ok((uploads, session))
}

/// The simulator's ports, and the sequence numbers of what it publishes.
struct SimPorts {
    ports: Ports,
    robot: u32,
    sequence: u64,
    states: FixedPublisher<RobotState>,
    interactions: FixedPublisher<Interaction>,
    commands: FixedSubscriber<Command>,
    tables: TableSubscriber,
    wake_learner: Waker,
    wake_planner: Waker,
    inbox: InboxListener,
}

impl SimPorts {
    fn open(names: &ServiceNames) -> Result<Self> {
        let ports = Ports::new(names.clone())?;
        Ok(Self {
            robot: names.robot_id(),
            sequence: 0,
            states: ports.publisher::<RobotState>(Topic::RobotState)?,
            interactions: ports.publisher::<Interaction>(Topic::Interaction)?,
            commands: ports.subscriber::<Command>(Topic::Command)?,
            tables: ports.table_subscriber()?,
            wake_learner: ports.waker(Inbox::Learner)?,
            wake_planner: ports.waker(Inbox::Planner)?,
            inbox: ports.inbox(Inbox::Simulator)?,
            ports,
        })
    }

    fn next_sequence(&mut self) -> u64 {
        self.sequence += 1;
        self.sequence - 1
    }

    fn send_state(&mut self, at: Position) -> Result<()> {
        let header = MessageHeader::new(self.robot, at.episode, at.step, self.next_sequence());
        let mut m = self.states.loan_uninit()?.write_payload(RobotState {
            header,
            x: at.pose.x,
            y: at.pose.y,
            theta: at.pose.theta,
        });
        m.payload_mut().header.stamp_now();
        m.send()?;
        Ok(())
    }

    /// Sends `i`; returns when it went out (ns, the header's stamp).
    fn send_interaction(&mut self, mut i: Interaction) -> Result<u64> {
        i.header.sequence = self.next_sequence();
        let mut m = self.interactions.loan_uninit()?.write_payload(i);
        m.payload_mut().header.stamp_now();
        let sent = m.payload().header.timestamp_ns;
        m.send()?;
        Ok(sent)
    }

    /// Hands every prediction table that came to `node`.
    fn take_tables(&self, node: &mut SimNode) -> Result<()> {
        while let Some(sample) = self.tables.receive()? {
            match node.on_table(sample.user_header(), sample.payload()) {
                Ok(_) | Err(ValidationError::Stale { .. }) => {}
                Err(e) => tracing::warn!("ignoring a prediction table: {e}"),
            }
        }
        Ok(())
    }
}

/// A finished episode: journaled as finished, then handed to the uploads.
fn episode_finished(
    journal: Option<&mut Journal>,
    uploads: Option<&UploadWorker>,
    episode: u64,
    record: EpisodeRecord,
) -> Result<()> {
    let stamp = unix_ms();
    if let Some(j) = journal {
        j.append(&JournalEntry::Finished {
            episode,
            recorded_at_ms: stamp,
        })?;
        j.sync()?;
    }
    // An upload fault must not stop the robot: the episode is still in the
    // records, and the fault is reported when the run ends.
    if let Some(u) = uploads
        && let Err(e) = u.finish_episode(episode, record, stamp)
    {
        tracing::error!("episode {episode} not handed to the upload thread: {e:#}");
    }
    Ok(())
}

/// Runs the episodes; returns their records (also written to `results`).
pub fn serve(config: &ServeConfig) -> Result<Vec<EpisodeRecord>> {
    check_step_budget(config.max_steps)?;
    let repertoire = Repertoire::load(&config.repertoire)?;
    let (uploads, session) = open_uploads(config, RepertoireId::of(&repertoire))?;
    let Start {
        mut node,
        mut journal,
        to_upload,
        republish,
    } = start(config, repertoire, session)?;
    let mut io = SimPorts::open(&config.names)?;
    if let Some(u) = &uploads {
        for (index, record, stamp) in to_upload {
            u.finish_episode(index, record, stamp)?;
        }
    }
    // The learner and the planner both listen to states and interactions.
    let ports = &io.ports;
    ports.wait_for_subscribers::<RobotState>(Topic::RobotState, 2, config.startup_timeout)?;
    ports.wait_for_subscribers::<Interaction>(Topic::Interaction, 2, config.startup_timeout)?;

    let mut timings = TimingLog::default();
    // The current state must go out: an episode's start, or a resumed run.
    let mut announce = true;
    let mut republish = republish;
    // When the last interaction was sent, for the loop latency.
    let mut interaction_sent: Option<u64> = None;
    let mut waiting_since = Instant::now();
    // A command is due: the state (or interaction) just went out.
    let mut command_due = true;
    // The command rules: one step per wake-up, a command held for its
    // table (crate::intake).
    let mut intake = CommandIntake::new(TABLE_WAIT);
    // SIGTERM or SIGINT (the supervisor stopping the run, or dying): finish
    // with what has been done, records, journal and spool intact.
    let mut stopped = false;
    while let Some(at) = node.position() {
        if announce {
            io.send_state(at)?;
            if let Some(i) = republish.take() {
                // The previous process may have died between journaling
                // this step and publishing it; a duplicate is stale.
                io.send_interaction(i)?;
            }
            io.wake_learner.notify()?;
            io.wake_planner.notify()?;
            announce = false;
            waiting_since = Instant::now();
            command_due = true;
        }
        let polled = match config.command_poll {
            Some(budget) if command_due => spin_until(budget, || Ok(io.commands.has_samples()?))?,
            _ => false,
        };
        command_due = false;
        if !polled && !sleep_until_woken(&io.inbox, WAKE_TIMEOUT)? {
            connect_late_joiners(&[&io.states, &io.interactions])?;
        }
        if io.ports.stop_requested() {
            tracing::info!("asked to stop at episode {} step {}", at.episode, at.step);
            stopped = true;
            break;
        }
        io.take_tables(&mut node)?;
        let taken = intake.take(&mut node, Instant::now(), || {
            Ok(io.commands.receive()?.map(|sample| Received {
                command: *sample.payload(),
                received_ns: monotonic_now_ns(),
                since: Instant::now(),
            }))
        })?;
        if let Some(t) = &taken
            && let (Some(sent), true) = (interaction_sent.take(), at.step > 0)
        {
            timings.record(at.episode, at.step - 1, sent, t.received_ns);
        }
        let Some(Taken { done, .. }) = taken else {
            if waiting_since.elapsed() > config.command_timeout {
                bail!(
                    "no command for episode {} step {} in {:?}: is the planner running?",
                    at.episode,
                    at.step,
                    config.command_timeout
                );
            }
            continue;
        };
        // Journaled before anything is published: a replacement process
        // resumes after this step, or executes it again, never both.
        if let Some(j) = &mut journal {
            j.append(&done.journal)?;
        }
        // The next state goes out before the interaction: the learner's
        // table for the next step follows the interaction, and the planner,
        // woken by that table, must find the state there.
        match node.position() {
            Some(next) if next.episode == at.episode => io.send_state(next)?,
            _ => announce = true, // a new episode (or the end) is announced next
        }
        interaction_sent = Some(io.send_interaction(done.interaction)?);
        // Only the learner is woken: the planner waits for its table, so
        // waking it here would be one context switch more per step on the
        // loop's critical path.
        hand_over(&io.wake_learner)?;
        waiting_since = Instant::now();
        command_due = true;
        if let Some(record) = done.finished {
            episode_finished(journal.as_mut(), uploads.as_ref(), at.episode, record)?;
        }
    }
    let records = node.records().to_vec();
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
