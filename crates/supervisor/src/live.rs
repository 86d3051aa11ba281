//! `colearn run`: the maze experiment as the live pipeline, one process per
//! role (simulator, learner, planner) talking over iceoryx2.
//!
//! The supervisor finds the process binaries beside its own executable,
//! starts the receivers first and the simulator last (it waits for their
//! subscriptions), watches them, and stops them with SIGTERM when the
//! simulator has written the run's records.
//!
//! A learner or planner that dies is started again: the new process cleans
//! up its predecessor's iceoryx2 resources and replays the current episode
//! from the interaction service's history before it publishes, so the run
//! goes on as if nothing happened. A learner can also be swapped while the
//! robot runs: the new one starts beside the old, and the old one is stopped
//! once the new one's heartbeat shows it has caught up. The simulator holds
//! the episode's world; if it dies the run fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::str::FromStr;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use ipc_ports::Ports;
use ipc_types::{Health, ProcessRole, RobotState, ServiceNames, Topic};
use sim_proc::Damage;
use sim_proc::world::{EpisodeRecord, load_records};

use crate::experiment::Model;

/// How often the supervisor looks at its processes.
const WATCH_PERIOD: Duration = Duration::from_millis(20);
/// How long a process may take to stop after SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);
/// Restarts allowed per role before the run fails.
pub const MAX_RESTARTS: usize = 5;

/// A process role the supervisor can restart or swap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `learner-proc`.
    Learner,
    /// `planner-proc`.
    Planner,
}

impl Role {
    /// The role's name in logs.
    pub fn name(self) -> &'static str {
        match self {
            Role::Learner => "learner",
            Role::Planner => "planner",
        }
    }
}

/// Something to do to a process once the run has seen `after_states` robot
/// states (one per step, across episodes): kill it with SIGKILL (fault
/// injection, for tests and drills) or swap it for a fresh one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Action {
    /// Which process.
    pub role: Role,
    /// After how many robot states.
    pub after_states: usize,
}

impl FromStr for Action {
    type Err = String;

    /// `learner@12` or `planner@5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (role, at) = s
            .split_once('@')
            .ok_or_else(|| format!("expected ROLE@STATES (learner@12), got {s:?}"))?;
        let role = match role {
            "learner" => Role::Learner,
            "planner" => Role::Planner,
            other => return Err(format!("role must be learner or planner, not {other:?}")),
        };
        let after_states = at
            .parse()
            .map_err(|_| format!("{at:?} is not a number of states"))?;
        Ok(Self { role, after_states })
    }
}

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
    /// The whole run fails after this long.
    pub timeout: Duration,
    /// Processes to kill (SIGKILL) during the run; they are restarted.
    pub kills: Vec<Action>,
    /// Learners to swap during the run (only the learner can be swapped).
    pub swaps: Vec<Action>,
}

/// What happened to the processes during a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunEvents {
    /// Restarts of dead processes, as (role, robot states seen by then).
    pub restarts: Vec<(&'static str, usize)>,
    /// Completed swaps, as (role, robot states seen when the old one stopped).
    pub swaps: Vec<(&'static str, usize)>,
}

/// The directory holding `sim-proc`, `learner-proc` and `planner-proc`:
/// `COLEARN_BIN_DIR` if set, else the directory of this executable.
pub fn binaries_dir() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("COLEARN_BIN_DIR") {
        return Ok(PathBuf::from(dir));
    }
    let exe = std::env::current_exe().context("cannot find the colearn executable")?;
    Ok(exe
        .parent()
        .context("the colearn executable has no directory")?
        .to_path_buf())
}

/// A child process the supervisor owns; it is stopped when dropped.
struct Managed {
    role: &'static str,
    binary: PathBuf,
    args: Vec<String>,
    log: PathBuf,
    child: Child,
}

impl Managed {
    fn spawn(role: &'static str, binary: &Path, args: &[String], log: &Path) -> Result<Self> {
        if !binary.exists() {
            bail!(
                "{} not found; build the workspace (cargo build --release) so it sits beside colearn",
                binary.display()
            );
        }
        let child = Self::start(binary, args, log)?;
        Ok(Self {
            role,
            binary: binary.to_path_buf(),
            args: args.to_vec(),
            log: log.to_path_buf(),
            child,
        })
    }

    fn start(binary: &Path, args: &[String], log: &Path) -> Result<Child> {
        // Appended: a restarted process's log follows its predecessor's.
        let log_file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        Process::new(binary)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log_file)
            .spawn()
            .with_context(|| format!("cannot start {}", binary.display()))
    }

    /// A second instance of the same process, beside this one.
    fn spawn_twin(&self) -> Result<Self> {
        Self::spawn(self.role, &self.binary, &self.args, &self.log)
    }

    /// Starts the process again after it died.
    fn restart(&mut self) -> Result<()> {
        let _ = self.child.wait();
        self.child = Self::start(&self.binary, &self.args, &self.log)?;
        Ok(())
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL, as a crash would.
    fn kill(&mut self) {
        let _ = self.child.kill();
    }

    fn exited(&mut self) -> Result<Option<ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    /// SIGTERM, then SIGKILL after [`STOP_GRACE`].
    fn stop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        if let Ok(pid) = i32::try_from(self.child.id()) {
            // SAFETY: kill(2) with a pid we spawned and still own (not yet reaped).
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
        let start = Instant::now();
        while start.elapsed() < STOP_GRACE {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(WATCH_PERIOD);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Managed {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Runs the episodes over the live pipeline and returns their records and
/// what happened to the processes.
pub fn run(live: &LiveRun) -> Result<(Vec<EpisodeRecord>, RunEvents)> {
    let bin = binaries_dir()?;
    std::fs::create_dir_all(&live.out)
        .with_context(|| format!("creating {}", live.out.display()))?;
    let namespace = format!("colearn-run-{}", std::process::id());
    let results = live.out.join("records.bin");
    let _ = std::fs::remove_file(&results);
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
    for role in ["learner", "planner", "sim"] {
        let _ = std::fs::remove_file(live.out.join(format!("{role}.log")));
    }
    // The supervisor watches progress and heartbeats like any subscriber.
    let ports = Ports::new(ServiceNames::new(&namespace, 1))?;
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let health = ports.subscriber::<Health>(Topic::Health)?;

    let mut learner = Managed::spawn(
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
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("learner.log"),
    )?;
    let mut planner = Managed::spawn(
        "planner",
        &bin.join("planner-proc"),
        &[
            vec!["--gaits".into(), live.gaits.to_string()],
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("planner.log"),
    )?;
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
            ],
            common.to_vec(),
        ]
        .concat(),
        &live.out.join("sim.log"),
    )?;

    let start = Instant::now();
    let mut events = RunEvents::default();
    let mut states_seen = 0usize;
    let mut kills = live.kills.clone();
    let mut swaps = live.swaps.clone();
    let mut swapping: Option<Managed> = None;
    let mut current_step = (0u64, 0u32);
    loop {
        while let Some(s) = states.receive()? {
            states_seen += 1;
            current_step = (s.payload().header.episode, s.payload().header.step);
        }
        // Faults and swaps that are due.
        for a in kills.extract_if(.., |a| states_seen >= a.after_states) {
            let p = match a.role {
                Role::Learner => &mut learner,
                Role::Planner => &mut planner,
            };
            eprintln!(
                "run: killing the {} (SIGKILL) after {states_seen} states",
                p.role
            );
            p.kill();
        }
        if swapping.is_none()
            && let Some(i) = swaps.iter().position(|a| states_seen >= a.after_states)
        {
            let a = swaps.remove(i);
            if a.role != Role::Learner {
                bail!("only the learner can be swapped");
            }
            eprintln!("run: swapping the learner after {states_seen} states");
            swapping = Some(learner.spawn_twin()?);
        }
        // A swap completes when the new learner's heartbeat reaches the step.
        let mut caught_up = false;
        while let Some(h) = health.receive()? {
            let h = *h.payload();
            if let Some(new) = &swapping
                && h.pid == new.pid()
                && h.role() == Some(ProcessRole::Learner)
                && (h.header.episode, h.header.step) >= current_step
            {
                caught_up = true;
            }
        }
        if caught_up && let Some(new) = swapping.take() {
            let mut old = std::mem::replace(&mut learner, new);
            old.stop();
            events.swaps.push(("learner", states_seen));
            eprintln!("run: the new learner caught up; the old one is stopped");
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
        for p in [&mut learner, &mut planner] {
            if let Some(status) = p.exited()? {
                let restarts = events.restarts.iter().filter(|r| r.0 == p.role).count();
                if restarts >= MAX_RESTARTS {
                    bail!(
                        "the {} died ({status}) {MAX_RESTARTS} times; see {}",
                        p.role,
                        live.out.join(format!("{}.log", p.role)).display()
                    );
                }
                eprintln!("run: the {} died ({status}); restarting it", p.role);
                p.restart()?;
                events.restarts.push((p.role, states_seen));
            }
        }
        if start.elapsed() > live.timeout {
            bail!("the run did not finish in {:?}", live.timeout);
        }
        std::thread::sleep(WATCH_PERIOD);
    }
    if let Some(mut new) = swapping {
        new.stop();
    }
    learner.stop();
    planner.stop();
    let records =
        load_records(&results).with_context(|| format!("reading {}", results.display()))?;
    Ok((records, events))
}
