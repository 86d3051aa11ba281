//! `colearn run`: the maze experiment as the live pipeline, one process per
//! role (simulator, learner, planner) talking over iceoryx2.
//!
//! The supervisor finds the process binaries beside its own executable,
//! starts the receivers first and the simulator last (it waits for their
//! subscriptions), watches them, and stops them with SIGTERM when the
//! simulator has written the run's records. A process that dies fails the
//! run with its name; restarting it is not implemented yet.

use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use sim_proc::Damage;
use sim_proc::world::{EpisodeRecord, load_records};

use crate::experiment::Model;

/// How often the supervisor looks at its processes.
const WATCH_PERIOD: Duration = Duration::from_millis(20);
/// How long a process may take to stop after SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);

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
        let log_file = std::fs::File::create(log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let child = Process::new(binary)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log_file)
            .spawn()
            .with_context(|| format!("cannot start {}", binary.display()))?;
        Ok(Self { role, child })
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

/// Runs the episodes over the live pipeline and returns their records.
pub fn run(live: &LiveRun) -> Result<Vec<EpisodeRecord>> {
    let bin = binaries_dir()?;
    std::fs::create_dir_all(&live.out)
        .with_context(|| format!("creating {}", live.out.display()))?;
    let namespace = format!("colearn-run-{}", std::process::id());
    let results = live.out.join("records.bin");
    let _ = std::fs::remove_file(&results);
    let repertoire = live.repertoire.display().to_string();
    let common = ["--namespace".to_string(), namespace.clone()];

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
    loop {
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
                bail!(
                    "the {} process died ({status}); see {}",
                    p.role,
                    live.out.join(format!("{}.log", p.role)).display()
                );
            }
        }
        if start.elapsed() > live.timeout {
            bail!("the run did not finish in {:?}", live.timeout);
        }
        std::thread::sleep(WATCH_PERIOD);
    }
    learner.stop();
    planner.stop();
    load_records(&results).with_context(|| format!("reading {}", results.display()))
}
