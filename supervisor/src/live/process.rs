//! The supervisor's child processes: spawned with their log, restarted,
//! killed (fault injection) or stopped (SIGTERM, then SIGKILL).

use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// How often a stopping process is checked.
const STOP_POLL: Duration = Duration::from_millis(20);
/// How long a process may take to stop after SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// The directory holding `sim-proc`, `learner-proc`, `planner-proc` and
/// `archive-proc`: `COLEARN_BIN_DIR` if set, else the directory of this
/// executable.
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
#[derive(Debug)]
pub struct Managed {
    /// Its role, for the log (`simulator`, `archive`, ...).
    pub role: &'static str,
    binary: PathBuf,
    args: Vec<String>,
    log: PathBuf,
    cpus: Vec<usize>,
    child: Child,
}

impl Managed {
    /// Starts `binary` with `args`, its stderr appended to `log`, on `cpus`
    /// (empty: anywhere).
    pub fn spawn(
        role: &'static str,
        binary: &Path,
        args: &[String],
        log: &Path,
        cpus: &[usize],
    ) -> Result<Self> {
        if !binary.exists() {
            bail!(
                "{} not found; build the workspace (cargo build --release) so it sits beside colearn",
                binary.display()
            );
        }
        let child = Self::start(role, binary, args, log, cpus)?;
        Ok(Self {
            role,
            binary: binary.to_path_buf(),
            args: args.to_vec(),
            log: log.to_path_buf(),
            cpus: cpus.to_vec(),
            child,
        })
    }

    fn start(
        role: &str,
        binary: &Path,
        args: &[String],
        log: &Path,
        cpus: &[usize],
    ) -> Result<Child> {
        // Appended: a restarted process's log follows its predecessor's.
        let log_file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        let mut command = Process::new(binary);
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::process::CommandExt;
            let supervisor = std::process::id();
            // SAFETY: prctl(PR_SET_PDEATHSIG) is async-signal-safe and
            // touches nothing but the child's own process attributes.
            unsafe {
                command.pre_exec(move || {
                    // A supervisor that dies (even by SIGKILL) takes its
                    // pipeline with it: SIGTERM, so each process still
                    // drops its ports cleanly. No orphans keep a namespace.
                    if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    // The supervisor died before the prctl: no signal will
                    // come, so do not start at all.
                    if u32::try_from(libc::getppid()).ok() != Some(supervisor) {
                        return Err(std::io::ErrorKind::BrokenPipe.into());
                    }
                    Ok(())
                });
            }
        }
        let child = command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log_file)
            .spawn()
            .with_context(|| format!("cannot start {}", binary.display()))?;
        // Pinned right after the start: its set-up is not latency-critical.
        if let Err(e) = ipc_ports::cpu::pin(child.id(), cpus) {
            tracing::warn!("cannot pin the {role} to CPU {cpus:?} ({e}); it runs anywhere");
        }
        Ok(child)
    }

    /// A second instance of the same process, beside this one.
    pub fn spawn_twin(&self) -> Result<Self> {
        Self::spawn(self.role, &self.binary, &self.args, &self.log, &self.cpus)
    }

    /// Starts the process again after it died.
    pub fn restart(&mut self) -> Result<()> {
        let _ = self.child.wait();
        self.child = Self::start(self.role, &self.binary, &self.args, &self.log, &self.cpus)?;
        Ok(())
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its log file.
    pub fn log(&self) -> &Path {
        &self.log
    }

    /// SIGKILL, as a crash would.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
    }

    pub fn exited(&mut self) -> Result<Option<ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    /// SIGTERM, then SIGKILL after [`STOP_GRACE`].
    pub fn stop(&mut self) {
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
            std::thread::sleep(STOP_POLL);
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
