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
//! so the run goes on as if nothing happened. A learner or planner can also
//! be swapped while the robot runs (`--swap`, or `colearn swap ROLE` from
//! another shell): the new one starts beside the old, and the old one is
//! stopped once the new one's heartbeat shows it has caught up. The
//! simulator holds the episode's world; if it dies the run fails.

mod actions;
mod placement;
mod process;

pub use actions::{Kill, Role, Swap};
pub use placement::{Placement, PlacementChoice};
pub use process::binaries_dir;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use ipc_ports::Ports;
use ipc_ports::control::{PendingSwap, SwapServer};
use ipc_ports::spin::PollPolicy;
use ipc_types::{Health, MessageHeader, RobotState, ServiceNames, SwapOutcome, SwapReply, Topic};
use sim_proc::Damage;
use sim_proc::world::{EpisodeRecord, load_records};

use crate::experiment::Model;
use process::Managed;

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

/// One live run.
#[derive(Clone, Debug)]
pub struct LiveRun {
    /// The repertoire file.
    pub repertoire: PathBuf,
    /// Gaits in it.
    pub gaits: usize,
    /// Damage, friction and torque scale of the environment.
    pub damage: Damage,
    /// Ground friction.
    pub friction: f64,
    /// Torque scale.
    pub torque: f64,
    /// The learner's model.
    pub model: Model,
    /// Episodes.
    pub starts: usize,
    /// Step budget per episode.
    pub max_steps: usize,
    /// Seed (the same episodes as `colearn maze` with this seed).
    pub seed: u64,
    /// Where the records and logs go.
    pub out: PathBuf,
    /// The episode archive (created if missing; it keeps every run's
    /// episodes).
    pub archive: PathBuf,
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
}

/// What happened to the processes during a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunEvents {
    /// Restarts of dead processes, as (role, robot states seen by then).
    pub restarts: Vec<(&'static str, usize)>,
    /// Completed swaps, as (role, robot states seen when the old one stopped).
    pub swaps: Vec<(&'static str, usize)>,
    /// Swaps given up, as (role, why).
    pub failed_swaps: Vec<(&'static str, String)>,
}

/// A swap under way.
struct SwapInProgress {
    role: Role,
    new: Managed,
    started: Instant,
    /// The `colearn swap` request to answer when it is over.
    reply_to: Option<PendingSwap>,
}

/// The processes that can be restarted and swapped.
struct Services {
    learner: Managed,
    planner: Managed,
    archive: Managed,
}

impl Services {
    fn get_mut(&mut self, role: Role) -> &mut Managed {
        match role {
            Role::Learner => &mut self.learner,
            Role::Planner => &mut self.planner,
            Role::Archive => &mut self.archive,
        }
    }
}

fn answer(
    request: Option<PendingSwap>,
    role: Role,
    outcome: SwapOutcome,
    pids: (u32, u32),
    at: (u64, u32),
) {
    if let Some(request) = request {
        let reply = SwapReply {
            header: MessageHeader::new(1, at.0, at.1, 0),
            role: role.process_role() as u32,
            outcome: outcome as u32,
            old_pid: pids.0,
            new_pid: pids.1,
        };
        // A `colearn swap` that went away cannot be told; nothing is lost.
        let _ = request.send_copy(reply);
    }
}

/// Starts `role`'s successor beside it. If it cannot start, the swap is
/// over at once: failed, answered, recorded; the old process keeps running.
fn start_swap(
    services: &mut Services,
    role: Role,
    reply_to: Option<PendingSwap>,
    events: &mut RunEvents,
    at: (u64, u32),
) -> Option<SwapInProgress> {
    let old = services.get_mut(role);
    match old.spawn_twin() {
        Ok(new) => Some(SwapInProgress {
            role,
            new,
            started: Instant::now(),
            reply_to,
        }),
        Err(e) => {
            let why = format!("the new process could not start: {e:#}");
            eprintln!("run: swap of the {} given up: {why}", role.name());
            answer(reply_to, role, SwapOutcome::Failed, (old.pid(), 0), at);
            events.failed_swaps.push((role.name(), why));
            None
        }
    }
}

/// Runs the episodes over the live pipeline and returns their records and
/// what happened to the processes.
pub fn run(live: &LiveRun) -> Result<(Vec<EpisodeRecord>, RunEvents)> {
    let bin = binaries_dir()?;
    std::fs::create_dir_all(&live.out)
        .with_context(|| format!("creating {}", live.out.display()))?;
    let namespace = live.namespace.clone();
    let results = live.out.join("records.bin");
    let _ = std::fs::remove_file(&results);
    let uploads = live.out.join("uploads.csv");
    let _ = std::fs::remove_file(&uploads);
    let repertoire = live.repertoire.display().to_string();
    let timings = live.out.join("timings");
    let _ = std::fs::remove_dir_all(&timings);
    std::fs::create_dir_all(&timings).with_context(|| format!("creating {}", timings.display()))?;
    let common = [
        "--namespace".to_string(),
        namespace.clone(),
        "--timings".to_string(),
        timings.display().to_string(),
    ];
    for role in ["learner", "planner", "sim", "archive"] {
        let _ = std::fs::remove_file(live.out.join(format!("{role}.log")));
    }
    // The supervisor watches progress and heartbeats like any subscriber,
    // and takes `colearn swap` requests.
    let ports = Ports::new(ServiceNames::new(&namespace, 1))?;
    let control = SwapServer::new(&ports)?;
    let analysis_cpus = live.placement.analysis();
    if let Err(e) = ipc_ports::cpu::pin(0, analysis_cpus) {
        eprintln!("run: cannot pin the supervisor to CPU {analysis_cpus:?} ({e})");
    }
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let health = ports.subscriber::<Health>(Topic::Health)?;

    let archive = Managed::spawn(
        "archive",
        &bin.join("archive-proc"),
        &[
            "serve".into(),
            "--db".into(),
            live.archive.display().to_string(),
            "--repertoire".into(),
            repertoire.clone(),
            "--namespace".into(),
            namespace.clone(),
        ],
        &live.out.join("archive.log"),
        analysis_cpus,
    )?;
    // The learner and the planner poll for their messages, or are woken.
    let poll_flag: Vec<String> = if live.placement.polls() {
        vec!["--poll".into()]
    } else {
        Vec::new()
    };
    let learner = Managed::spawn(
        "learner",
        &bin.join("learner-proc"),
        &[
            vec![
                "--repertoire".into(),
                repertoire.clone(),
                "--model".into(),
                live.model.name().into(),
                "--capacity".into(),
                live.max_steps.to_string(),
            ],
            poll_flag.clone(),
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("learner.log"),
        live.placement.learner(),
    )?;
    let planner = Managed::spawn(
        "planner",
        &bin.join("planner-proc"),
        &[
            vec!["--gaits".into(), live.gaits.to_string()],
            poll_flag,
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("planner.log"),
        live.placement.planner(),
    )?;
    let mut services = Services {
        learner,
        planner,
        archive,
    };
    let mut sim = Managed::spawn(
        "simulator",
        &bin.join("sim-proc"),
        &[
            vec![
                "serve".into(),
                "--repertoire".into(),
                repertoire,
                "--env".into(),
                live.damage.to_string(),
                "--friction".into(),
                live.friction.to_string(),
                "--torque".into(),
                live.torque.to_string(),
                "--starts".into(),
                live.starts.to_string(),
                "--seed".into(),
                live.seed.to_string(),
                "--max-steps".into(),
                live.max_steps.to_string(),
                "--results".into(),
                results.display().to_string(),
                "--spool".into(),
                live.out.join("spool").display().to_string(),
                "--upload-log".into(),
                uploads.display().to_string(),
                "--upload-wait".into(),
                UPLOAD_WAIT.as_secs_f64().to_string(),
            ],
            if live.placement.polls() {
                vec![
                    "--command-poll-us".into(),
                    PollPolicy::default().budget.as_micros().to_string(),
                ]
            } else {
                Vec::new()
            },
            if analysis_cpus.is_empty() {
                Vec::new()
            } else {
                vec![
                    "--upload-cpus".into(),
                    analysis_cpus
                        .iter()
                        .map(usize::to_string)
                        .collect::<Vec<_>>()
                        .join(","),
                ]
            },
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("sim.log"),
        live.placement.simulator(),
    )?;

    let start = Instant::now();
    let mut events = RunEvents::default();
    let mut states_seen = 0usize;
    let mut kills = live.kills.clone();
    let mut swaps = live.swaps.clone();
    let mut swapping: Option<SwapInProgress> = None;
    let mut held_down: HashMap<Role, Instant> = HashMap::new();
    let mut current_step = (0u64, 0u32);
    loop {
        while let Some(s) = states.receive()? {
            states_seen += 1;
            current_step = (s.payload().header.episode, s.payload().header.step);
        }
        // Faults that are due.
        for k in kills.extract_if(.., |k| states_seen >= k.after_states) {
            let p = services.get_mut(k.role);
            eprintln!(
                "run: killing the {} (SIGKILL) after {states_seen} states{}",
                p.role,
                if k.down_for.is_zero() {
                    String::new()
                } else {
                    format!(", down for {:?}", k.down_for)
                }
            );
            p.kill();
            held_down.insert(k.role, Instant::now() + k.down_for);
        }
        // Swaps: one at a time, from the command line or `colearn swap`.
        while let Some(request) = control.receive()? {
            let role = request.payload().role().and_then(Role::from_process_role);
            match role {
                _ if swapping.is_some() => answer(
                    Some(request),
                    role.unwrap_or(Role::Learner),
                    SwapOutcome::Busy,
                    (0, 0),
                    current_step,
                ),
                Some(role) if role.swappable() => {
                    eprintln!(
                        "run: swapping the {} (asked by colearn swap) after {states_seen} states",
                        role.name()
                    );
                    swapping = start_swap(
                        &mut services,
                        role,
                        Some(request),
                        &mut events,
                        current_step,
                    );
                }
                _ => answer(
                    Some(request),
                    role.unwrap_or(Role::Learner),
                    SwapOutcome::NotSwappable,
                    (0, 0),
                    current_step,
                ),
            }
        }
        if swapping.is_none()
            && let Some(i) = swaps.iter().position(|a| states_seen >= a.after_states)
        {
            let a = swaps.remove(i);
            eprintln!(
                "run: swapping the {} after {states_seen} states",
                a.role.name()
            );
            swapping = start_swap(&mut services, a.role, None, &mut events, current_step);
        }
        // A swap completes when the new process's heartbeat reaches the step.
        let mut caught_up = false;
        while let Some(h) = health.receive()? {
            let h = *h.payload();
            if let Some(swap) = &swapping
                && h.pid == swap.new.pid()
                && h.role() == Some(swap.role.process_role())
                && (h.header.episode, h.header.step) >= current_step
            {
                caught_up = true;
            }
        }
        if let Some(mut swap) = swapping.take() {
            let role = swap.role;
            if caught_up {
                let old = services.get_mut(role);
                let old_pid = old.pid();
                let new_pid = swap.new.pid();
                let mut old = std::mem::replace(old, swap.new);
                old.stop();
                events.swaps.push((role.name(), states_seen));
                eprintln!(
                    "run: the new {} caught up; the old one is stopped",
                    role.name()
                );
                answer(
                    swap.reply_to,
                    role,
                    SwapOutcome::Done,
                    (old_pid, new_pid),
                    current_step,
                );
            } else if let Some(why) = match swap.new.exited()? {
                Some(status) => Some(format!("the new process exited ({status})")),
                None if swap.started.elapsed() > SWAP_TIMEOUT => Some(format!(
                    "the new process did not catch up in {SWAP_TIMEOUT:?}"
                )),
                None => None,
            } {
                eprintln!(
                    "run: swap of the {} given up: {why}; the old one keeps running",
                    role.name()
                );
                swap.new.stop();
                answer(
                    swap.reply_to,
                    role,
                    SwapOutcome::Failed,
                    (services.get_mut(role).pid(), 0),
                    current_step,
                );
                events.failed_swaps.push((role.name(), why));
            } else {
                swapping = Some(swap);
            }
        }

        if let Some(status) = sim.exited()? {
            if !status.success() {
                bail!(
                    "the simulator failed ({status}); see {}",
                    live.out.join("sim.log").display()
                );
            }
            break;
        }
        for role in [Role::Learner, Role::Planner, Role::Archive] {
            let p = services.get_mut(role);
            let Some(status) = p.exited()? else { continue };
            if held_down
                .get(&role)
                .is_some_and(|until| Instant::now() < *until)
            {
                continue;
            }
            let restarts = events.restarts.iter().filter(|r| r.0 == p.role).count();
            if restarts >= MAX_RESTARTS {
                bail!(
                    "the {} died ({status}) {MAX_RESTARTS} times; see {}",
                    p.role,
                    p.log().display()
                );
            }
            eprintln!("run: the {} died ({status}); restarting it", p.role);
            p.restart()?;
            events.restarts.push((p.role, states_seen));
        }
        if start.elapsed() > live.timeout {
            bail!("the run did not finish in {:?}", live.timeout);
        }
        std::thread::sleep(WATCH_PERIOD);
    }
    if let Some(mut swap) = swapping {
        swap.new.stop();
        answer(
            swap.reply_to,
            swap.role,
            SwapOutcome::RunEnded,
            (0, 0),
            current_step,
        );
    }
    services.learner.stop();
    services.planner.stop();
    // Last: the robot has had its answers, and SIGTERM lets the archive
    // finish the request it holds.
    services.archive.stop();
    let records =
        load_records(&results).with_context(|| format!("reading {}", results.display()))?;
    Ok((records, events))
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
