//! `colearn run`: the maze experiment as the live pipeline, one process per
//! role (simulator, learner, planner, archive) talking over iceoryx2.
//!
//! The supervisor finds the process binaries beside its own executable,
//! starts the archive and the receivers first and the simulator last (it
//! waits for their subscriptions), watches them, and stops them with SIGTERM
//! when the simulator has written the run's records and its uploads are
//! answered (or [`UPLOAD_WAIT`] has passed: what is unanswered stays in the
//! robot's spool for its next run).
//!
//! A learner, planner or archive that dies is started again: the new process
//! cleans up its predecessor's iceoryx2 resources; a learner or planner
//! replays the current episode from the services' history before it
//! publishes, and the robot resends any upload the archive did not answer,
//! so the run goes on as if nothing happened. A simulator that dies is
//! started again on its journal and resumes the episode at the step it was
//! in. A learner or planner can also be swapped while the robot runs
//! (`--swap`, or `colearn swap ROLE` from another shell): the new one starts
//! beside the old, and the old one is stopped once the new one's heartbeat
//! shows it has caught up.
//!
//! Every decision is [`Supervision`]'s (plain state, tested without
//! processes); [`run`] carries its actions out. The watch loop polls: its
//! inputs are iceoryx2 subscribers and child exits, which no channel carries.

mod actions;
mod placement;
mod process;
mod supervision;

pub use actions::{Kill, Role, Swap};
pub use placement::{Placement, PlacementChoice};
pub use process::Managed;
pub use process::binaries_dir;
pub use supervision::{Action, Limits, RunEvents, Supervision};

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use archive_proc::cli::ServeArgs as ArchiveArgs;
use ipc_ports::Ports;
use ipc_ports::control::{PendingSwap, SwapServer};
use ipc_ports::spin::PollPolicy;
use ipc_types::{Health, MessageHeader, RobotState, ServiceNames, SwapOutcome, SwapReply, Topic};
use learner_proc::cli::LearnerArgs;
pub use planner_proc::PlannerKind;
use planner_proc::cli::PlannerArgs;
use sim_proc::cli::EnvironmentArgs;
use sim_proc::cli::{EpisodeArgs, ServeArgs as SimulatorArgs};
use sim_proc::world::{EpisodeRecord, load_records};

use learner_proc::Model;

/// How often the supervisor looks at its processes.
const WATCH_PERIOD: Duration = Duration::from_millis(20);
/// Restarts allowed per role before the run fails.
pub const MAX_RESTARTS: usize = 5;
/// How long a swap's new process may take to catch up before the swap is
/// given up (the old process keeps running).
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the robot waits after its last episode for the archive's
/// answers (a run's archive outage must end before this).
pub const UPLOAD_WAIT: Duration = Duration::from_secs(60);

/// The file in a run's output directory where a mixture learner logs the
/// weights behind every table (`learner_proc::weights_log`).
pub const WEIGHTS_LOG: &str = "weights.csv";

/// The files a mixture learner (dpmm-xy, dpmm-arc) of a live run reads.
#[derive(Clone, Debug)]
pub struct MixtureFiles {
    /// The offline directory (its basis and priors).
    pub offline: PathBuf,
    /// The system to start with (without it: RTE until one is published).
    pub system: Option<PathBuf>,
}

/// One live run.
#[derive(Clone, Debug)]
pub struct LiveRun {
    /// The repertoire file.
    pub repertoire: PathBuf,
    /// Gaits in it.
    pub gaits: usize,
    /// The environment, and the seed of the starts and the perturbation
    /// (the same episodes as `colearn maze` with these options).
    pub environment: EnvironmentArgs,
    /// The learner's model.
    pub model: Model,
    /// What a mixture learner (dpmm-xy, dpmm-arc) reads, if it is one.
    pub mixture: Option<MixtureFiles>,
    /// Episodes.
    pub starts: usize,
    /// Step budget per episode.
    pub max_steps: usize,
    /// The robot's id (its services and its episodes' ids).
    pub robot: u32,
    /// Where the records and logs go.
    pub out: PathBuf,
    /// The archive the robot uploads to.
    pub archive: ArchiveChoice,
    /// The iceoryx2 namespace: one running pipeline per namespace.
    pub namespace: String,
    /// The whole run fails after this long.
    pub timeout: Duration,
    /// Processes to kill (SIGKILL) during the run; they are restarted.
    pub kills: Vec<Kill>,
    /// Processes to swap during the run.
    pub swaps: Vec<Swap>,
    /// Which CPUs the processes run on.
    pub placement: Placement,
    /// The planner's objective.
    pub planner: planner_proc::PlannerKind,
    /// The network namespace the robot's processes run in (a file such as
    /// `/var/run/netns/NAME`: a robot on a host of its own); `None`: the
    /// supervisor's. Their shared memory is the host's either way: only
    /// the iceoryx2 namespace separates that.
    pub network: Option<PathBuf>,
}

/// Which archive a run's robot uploads to.
#[derive(Clone, Debug)]
pub enum ArchiveChoice {
    /// The run starts (and restarts) its own `archive-proc serve` on this
    /// file (created if missing; it keeps every run's episodes).
    Own(PathBuf),
    /// Another process serves the namespace's archive (a fleet's, for
    /// several robots): the run starts none, and its robot's uploads wait in
    /// its spool while that archive is down.
    Shared,
}

/// The run's processes.
struct Processes {
    simulator: Managed,
    learner: Managed,
    planner: Managed,
    /// `None` when the archive is shared.
    archive: Option<Managed>,
    /// A swap's successor, while it catches up.
    successor: Option<(Role, Managed)>,
    /// The `colearn swap` request waiting for the swap under way.
    reply_to: Option<PendingSwap>,
}

impl Processes {
    /// The process of `role`, if this run has one (a shared archive is
    /// another's).
    fn get_mut(&mut self, role: Role) -> Option<&mut Managed> {
        match role {
            Role::Simulator => Some(&mut self.simulator),
            Role::Learner => Some(&mut self.learner),
            Role::Planner => Some(&mut self.planner),
            Role::Archive => self.archive.as_mut(),
        }
    }

    /// Answers the `colearn swap` that asked for the swap of `role`, if one did.
    fn answer(
        &mut self,
        robot: u32,
        role: Role,
        outcome: SwapOutcome,
        pids: (u32, u32),
        at: (u64, u32),
    ) {
        if let Some(request) = self.reply_to.take() {
            answer(
                request,
                robot,
                role.process_role() as u32,
                outcome,
                pids,
                at,
            );
        }
    }
}

fn answer(
    request: PendingSwap,
    robot: u32,
    role: u32,
    outcome: SwapOutcome,
    pids: (u32, u32),
    at: (u64, u32),
) {
    let reply = SwapReply {
        header: MessageHeader::new(robot, at.0, at.1, 0),
        role,
        outcome: outcome as u32,
        old_pid: pids.0,
        new_pid: pids.1,
    };
    // A `colearn swap` that went away cannot be told; nothing is lost.
    let _ = request.send_copy(reply);
}

/// A run's files in its output directory.
struct RunFiles {
    /// The simulator's episode records.
    results: PathBuf,
    /// The simulator's journal.
    journal: PathBuf,
    /// The simulator's upload log.
    uploads: PathBuf,
    /// The processes' per-step timestamps.
    timings: PathBuf,
    /// A mixture learner's weights behind every table.
    weights: PathBuf,
}

impl RunFiles {
    /// The files of a new run in `out`: what an earlier run left there
    /// (records, a journal that must not be resumed, logs, timings) is
    /// removed.
    fn fresh(out: &Path) -> Result<Self> {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let files = Self {
            results: out.join("records.bin"),
            journal: out.join("journal.bin"),
            uploads: out.join("uploads.csv"),
            timings: out.join("timings"),
            weights: out.join(WEIGHTS_LOG),
        };
        for file in [
            &files.results,
            &files.journal,
            &files.uploads,
            &files.weights,
        ] {
            let _ = std::fs::remove_file(file);
        }
        let _ = std::fs::remove_dir_all(&files.timings);
        std::fs::create_dir_all(&files.timings)
            .with_context(|| format!("creating {}", files.timings.display()))?;
        for role in ["learner", "planner", "sim", "archive"] {
            let _ = std::fs::remove_file(out.join(format!("{role}.log")));
        }
        Ok(files)
    }
}

/// Starts the run's processes from their typed command lines: the archive
/// (unless shared) and the receivers first, the simulator last.
fn spawn_processes(
    live: &LiveRun,
    bin: &Path,
    files: &RunFiles,
    analysis_cpus: &[usize],
) -> Result<Processes> {
    // The run's own archive stores, it does not re-cluster: its first
    // systems would be of this run's few episodes, numbered from 1 like the
    // system the learner starts with (see docs/architecture.md).
    let archive = match &live.archive {
        ArchiveChoice::Own(db) => Some(Managed::spawn_in_network(
            "archive",
            &bin.join("archive-proc"),
            &archive_serve_args(db, &live.repertoire, &live.namespace).to_args(),
            &live.out.join("archive.log"),
            analysis_cpus,
            live.network.as_deref(),
        )?),
        ArchiveChoice::Shared => None,
    };
    // The learner and the planner poll for their messages, or are woken.
    let learner_args = LearnerArgs {
        repertoire: live.repertoire.clone(),
        model: live.model,
        capacity: live.max_steps,
        robot: live.robot,
        namespace: live.namespace.clone(),
        timings: Some(files.timings.clone()),
        weights_log: live.mixture.is_some().then(|| files.weights.clone()),
        poll: live.placement.polls(),
        offline: live.mixture.as_ref().map(|m| m.offline.clone()),
        system: live.mixture.as_ref().and_then(|m| m.system.clone()),
        // The risk planner prices gaits by the variances at the method's
        // factor (docs/method.md item 20); the others read none.
        variance_scale: if live.planner == planner_proc::PlannerKind::Risk {
            learner_proc::calibration::risk_variance_factor(live.model)
        } else {
            1.0
        },
    };
    let learner = Managed::spawn_in_network(
        "learner",
        &bin.join("learner-proc"),
        &learner_args.to_args(),
        &live.out.join("learner.log"),
        live.placement.learner(),
        live.network.as_deref(),
    )?;
    let planner_args = PlannerArgs {
        gaits: live.gaits,
        robot: live.robot,
        namespace: live.namespace.clone(),
        timings: Some(files.timings.clone()),
        poll: live.placement.polls(),
        planner: live.planner,
    };
    let planner = Managed::spawn_in_network(
        "planner",
        &bin.join("planner-proc"),
        &planner_args.to_args(),
        &live.out.join("planner.log"),
        live.placement.planner(),
        live.network.as_deref(),
    )?;
    let simulator_args = SimulatorArgs {
        episodes: EpisodeArgs {
            repertoire: live.repertoire.clone(),
            env: live.environment,
            starts: live.starts,
            max_steps: live.max_steps,
        },
        robot: live.robot,
        namespace: live.namespace.clone(),
        results: files.results.clone(),
        journal: Some(files.journal.clone()),
        timings: Some(files.timings.clone()),
        spool: Some(live.out.join("spool")),
        no_upload: false,
        session: None,
        upload_wait: UPLOAD_WAIT,
        upload_log: Some(files.uploads.clone()),
        upload_cpus: analysis_cpus.to_vec(),
        command_poll_us: live
            .placement
            .polls()
            .then(|| PollPolicy::default().budget.as_micros() as u64),
    };
    let simulator = Managed::spawn_in_network(
        "simulator",
        &bin.join("sim-proc"),
        &simulator_args.to_args(),
        &live.out.join("sim.log"),
        live.placement.simulator(),
        live.network.as_deref(),
    )?;
    Ok(Processes {
        simulator,
        learner,
        planner,
        archive,
        successor: None,
        reply_to: None,
    })
}

/// Carries out one of [`Supervision`]'s actions; `true` when the run is
/// over.
fn carry_out(
    action: Action,
    processes: &mut Processes,
    supervision: &mut Supervision,
    robot: u32,
) -> Result<bool> {
    match action {
        Action::Kill { role, down_for } => {
            tracing::info!(
                "killing the {} (SIGKILL) after {} states{}",
                role.name(),
                supervision.states_seen(),
                if down_for.is_zero() {
                    String::new()
                } else {
                    format!(", down for {down_for:?}")
                }
            );
            if let Some(p) = processes.get_mut(role) {
                p.kill();
            }
        }
        Action::StartSwap { role } => {
            tracing::info!(
                "swapping the {}{} after {} states",
                role.name(),
                if supervision.swap_asked() {
                    " (asked by colearn swap)"
                } else {
                    ""
                },
                supervision.states_seen()
            );
            let twin = processes
                .get_mut(role)
                .context("no process of that role to swap")
                .and_then(|p| p.spawn_twin());
            match twin {
                Ok(new) => {
                    supervision.swap_started(new.pid());
                    processes.successor = Some((role, new));
                }
                Err(e) => {
                    let why = format!("the new process could not start: {e:#}");
                    if let Some(Action::AbandonSwap { role, why }) =
                        supervision.swap_not_started(why)
                    {
                        abandon_swap(processes, role, &why, robot, supervision.at());
                    }
                }
            }
        }
        Action::CompleteSwap { role } => {
            let Some((_, new)) = processes.successor.take() else {
                return Ok(false);
            };
            let new_pid = new.pid();
            let Some(slot) = processes.get_mut(role) else {
                return Ok(false);
            };
            let mut old = std::mem::replace(slot, new);
            let old_pid = old.pid();
            old.stop();
            tracing::info!("the new {} caught up; the old one is stopped", role.name());
            processes.answer(
                robot,
                role,
                SwapOutcome::Done,
                (old_pid, new_pid),
                supervision.at(),
            );
        }
        Action::AbandonSwap { role, why } => {
            abandon_swap(processes, role, &why, robot, supervision.at());
        }
        Action::Answer { .. } => {} // answered where the request was taken
        Action::Restart { role } => {
            let Some(p) = processes.get_mut(role) else {
                return Ok(false);
            };
            // A swap completed in this same round may have put a
            // live successor in the dead process's place.
            if p.exited()?.is_some() {
                tracing::warn!("the {} died; restarting it", role.name());
                p.restart()?;
            }
        }
        Action::Fail { role, why } => match processes.get_mut(role) {
            Some(p) => bail!("{why}; see {}", p.log().display()),
            None => bail!("{why}"),
        },
        Action::Finish => return Ok(true),
    }
    Ok(false)
}

/// Runs the episodes over the live pipeline and returns their records and
/// what happened to the processes.
pub fn run(live: &LiveRun) -> Result<(Vec<EpisodeRecord>, RunEvents)> {
    if matches!(live.archive, ArchiveChoice::Shared)
        && live.kills.iter().any(|k| k.role == Role::Archive)
    {
        bail!("a shared archive is not this run's to kill: kill it where it was started");
    }
    let bin = binaries_dir()?;
    std::fs::create_dir_all(&live.out)
        .with_context(|| format!("creating {}", live.out.display()))?;
    let files = RunFiles::fresh(&live.out)?;
    let namespace = live.namespace.clone();
    // The supervisor watches progress and heartbeats like any subscriber,
    // and takes `colearn swap` requests.
    let ports = Ports::new(ServiceNames::new(&namespace, live.robot))?;
    let control = SwapServer::new(&ports)?;
    let analysis_cpus = live.placement.analysis();
    if let Err(e) = ipc_ports::cpu::pin(0, analysis_cpus) {
        tracing::warn!("cannot pin the supervisor to CPU {analysis_cpus:?} ({e})");
    }
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let health = ports.subscriber::<Health>(Topic::Health)?;
    // The mixture's weights carry the version of the system behind each
    // table (a learner without a mixture publishes none).
    let weights = ports.weights_subscriber()?;

    let mut processes = spawn_processes(live, &bin, &files, analysis_cpus)?;

    let start = Instant::now();
    let mut supervision = Supervision::new(
        Limits {
            max_restarts: MAX_RESTARTS,
            swap_timeout: SWAP_TIMEOUT,
        },
        live.kills.clone(),
        live.swaps.clone(),
    );
    let mut actions: Vec<Action> = Vec::new();
    'watch: loop {
        let now = Instant::now();
        while let Some(s) = states.receive()? {
            supervision.on_state(s.payload().header.episode, s.payload().header.step);
        }
        actions.extend(supervision.due(now));
        // Swaps: one at a time, from the command line or `colearn swap`.
        while let Some(request) = control.receive()? {
            let role = request.payload().role;
            match supervision.on_swap_request(role, now) {
                Action::Answer { role, outcome } => {
                    answer(request, live.robot, role, outcome, (0, 0), supervision.at())
                }
                action => {
                    processes.reply_to = Some(request);
                    actions.push(action);
                }
            }
        }
        while let Some(h) = health.receive()? {
            actions.extend(supervision.on_heartbeat(h.payload()));
        }
        while let Some(w) = weights.receive()? {
            let h = w.user_header();
            supervision.on_system_version(h.header.episode, h.system_version);
        }
        let successor_exited = match &mut processes.successor {
            Some((_, p)) => p.exited()?.map(|status| status.to_string()),
            None => None,
        };
        actions.extend(supervision.check_swap(successor_exited, now));
        for role in [Role::Simulator, Role::Learner, Role::Planner, Role::Archive] {
            let Some(process) = processes.get_mut(role) else {
                continue;
            };
            if let Some(status) = process.exited()? {
                actions.extend(supervision.on_exit(
                    role,
                    status.success(),
                    &status.to_string(),
                    now,
                ));
            }
        }
        for action in actions.drain(..) {
            if carry_out(action, &mut processes, &mut supervision, live.robot)? {
                break 'watch;
            }
        }
        if start.elapsed() > live.timeout {
            bail!("the run did not finish in {:?}", live.timeout);
        }
        std::thread::sleep(WATCH_PERIOD);
    }
    if let Some(role) = supervision.end() {
        if let Some((_, mut new)) = processes.successor.take() {
            new.stop();
        }
        processes.answer(
            live.robot,
            role,
            SwapOutcome::RunEnded,
            (0, 0),
            supervision.at(),
        );
    }
    processes.learner.stop();
    processes.planner.stop();
    // Last: the robot has had its answers, and SIGTERM lets the archive
    // finish the request it holds.
    if let Some(archive) = &mut processes.archive {
        archive.stop();
    }
    // What a process killed without a successor left in the domain.
    match ipc_ports::clean_up_domain(&namespace) {
        Ok(0) => {}
        Ok(n) => tracing::info!("cleaned up {n} dead iceoryx2 node(s) of {namespace}"),
        Err(e) => tracing::warn!("cannot clean up the dead nodes of {namespace}: {e}"),
    }
    let records = load_records(&files.results)
        .with_context(|| format!("reading {}", files.results.display()))?;
    Ok((records, supervision.events().clone()))
}

/// Carries out an abandoned swap: the successor stopped, the asker answered.
fn abandon_swap(processes: &mut Processes, role: Role, why: &str, robot: u32, at: (u64, u32)) {
    tracing::warn!(
        "swap of the {} given up: {why}; the old one keeps running",
        role.name()
    );
    if let Some((_, mut new)) = processes.successor.take() {
        new.stop();
    }
    let old_pid = processes.get_mut(role).map_or(0, |p| p.pid());
    processes.answer(robot, role, SwapOutcome::Failed, (old_pid, 0), at);
}

/// How the run's uploads went, from the simulator's upload log: (episodes
/// stored, of which sent more than once, rejected).
pub fn upload_summary(out: &Path) -> Result<(usize, usize, usize)> {
    let path = out.join("uploads.csv");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let (mut stored, mut resent, mut rejected) = (0, 0, 0);
    for line in text.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let [_, outcome, attempts, _] = fields[..] else {
            bail!("{}: malformed row {line:?}", path.display());
        };
        match outcome {
            "stored" | "already-stored" => stored += 1,
            "rejected" => rejected += 1,
            _ => {}
        }
        if attempts.parse::<u32>().unwrap_or(0) > 1 {
            resent += 1;
        }
    }
    Ok((stored, resent, rejected))
}

/// `archive-proc serve`'s arguments: the archive `db` bound to
/// `repertoire`, serving `namespace`, not re-clustering.
pub fn archive_serve_args(db: &Path, repertoire: &Path, namespace: &str) -> ArchiveArgs {
    ArchiveArgs {
        repertoire: Some(repertoire.to_path_buf()),
        ..ArchiveArgs::storing(db.to_path_buf(), namespace)
    }
}
