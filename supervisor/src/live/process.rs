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
    /// The network namespace it runs in (a file such as
    /// `/var/run/netns/NAME`); `None`: the supervisor's.
    network: Option<PathBuf>,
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
        Self::spawn_in_network(role, binary, args, log, cpus, None)
    }

    /// As [`Managed::spawn`], in the network namespace `network` (a file
    /// such as `/var/run/netns/NAME`, made by `ip netns add`), and so again
    /// when restarted: a robot on a host of its own.
    pub fn spawn_in_network(
        role: &'static str,
        binary: &Path,
        args: &[String],
        log: &Path,
        cpus: &[usize],
        network: Option<&Path>,
    ) -> Result<Self> {
        if !binary.exists() {
            bail!(
                "{} not found; build the workspace (cargo build --release) so it sits beside colearn",
                binary.display()
            );
        }
        let child = Self::start(role, binary, args, log, cpus, network)?;
        Ok(Self {
            role,
            binary: binary.to_path_buf(),
            args: args.to_vec(),
            log: log.to_path_buf(),
            cpus: cpus.to_vec(),
            network: network.map(Path::to_path_buf),
            child,
        })
    }

    fn start(
        role: &str,
        binary: &Path,
        args: &[String],
        log: &Path,
        cpus: &[usize],
        network: Option<&Path>,
    ) -> Result<Child> {
        // Appended: a restarted process's log follows its predecessor's.
        let log_file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        let mut command = Process::new(binary);
        // Opened here, entered in the child before it runs (setns(2)); held
        // open until the spawn returns.
        let network_file = network
            .map(|path| {
                std::fs::File::open(path).with_context(|| {
                    format!(
                        "cannot open the network namespace {} for the {role}",
                        path.display()
                    )
                })
            })
            .transpose()?;
        #[cfg(not(target_os = "linux"))]
        if network_file.is_some() {
            bail!("network namespaces are Linux's; the {role} cannot run in one here");
        }
        #[cfg(target_os = "linux")]
        {
            use std::os::fd::AsRawFd;
            use std::os::unix::process::CommandExt;
            let network_fd = network_file.as_ref().map(|f| f.as_raw_fd());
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
                    // SAFETY (as above): setns(2) on a descriptor the
                    // parent opened changes only this child's namespace.
                    if let Some(fd) = network_fd
                        && libc::setns(fd, libc::CLONE_NEWNET) != 0
                    {
                        return Err(std::io::Error::last_os_error());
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

    /// This process's command started once more, as it was the first time.
    fn launch(&self) -> Result<Child> {
        Self::start(
            self.role,
            &self.binary,
            &self.args,
            &self.log,
            &self.cpus,
            self.network.as_deref(),
        )
    }

    /// A second instance of the same process, beside this one.
    pub fn spawn_twin(&self) -> Result<Self> {
        Ok(Self {
            role: self.role,
            binary: self.binary.clone(),
            args: self.args.clone(),
            log: self.log.clone(),
            cpus: self.cpus.clone(),
            network: self.network.clone(),
            child: self.launch()?,
        })
    }

    /// Starts the process again after it died.
    pub fn restart(&mut self) -> Result<()> {
        let _ = self.child.wait();
        self.child = self.launch()?;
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
