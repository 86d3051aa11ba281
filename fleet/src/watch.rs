//! The fleet's watch over its archive processes.

use std::time::Duration;

use anyhow::Result;
use supervisor::live::{self, Action, Limits, Managed, Role, Supervision};

/// The fleet's watch over its archive processes: the kill it was asked to
/// inject, and restarting a dead one once its down time is over. Whether a
/// dead archive is restarted or given up is [`Supervision`]'s rule, one per
/// archive, with the same restart limit as a robot's processes: a
/// crash-looping archive is given up after [`live::MAX_RESTARTS`], and the
/// fleet fails once its robots are done (their episodes wait in their
/// spools).
pub(crate) struct ArchiveWatch {
    /// The kills still to inject, soonest last.
    kill_at: Vec<std::time::Instant>,
    /// An injected kill's archives wait for their restart.
    killed: bool,
    down_for: Duration,
    down_until: Option<std::time::Instant>,
    /// Per archive, its supervision.
    supervision: Vec<Supervision>,
    /// Why an archive was given up, with its log.
    pub(crate) given_up: Option<String>,
}

impl ArchiveWatch {
    /// A watch over `archives` archives, killing them each of `kill_after`
    /// seconds from now and holding them down for `down` seconds each time.
    pub(crate) fn new(kill_after: &[f64], down: f64, archives: usize) -> Self {
        let now = std::time::Instant::now();
        let mut kill_at: Vec<std::time::Instant> = kill_after
            .iter()
            .map(|&s| now + Duration::from_secs_f64(s))
            .collect();
        kill_at.sort_by(|a, b| b.cmp(a));
        let limits = Limits {
            max_restarts: live::MAX_RESTARTS,
            swap_timeout: live::SWAP_TIMEOUT,
        };
        Self {
            kill_at,
            killed: false,
            down_for: Duration::from_secs_f64(down),
            down_until: None,
            supervision: (0..archives)
                .map(|_| Supervision::new(limits, Vec::new(), Vec::new()))
                .collect(),
            given_up: None,
        }
    }

    pub(crate) fn tick(&mut self, archives: &mut [Managed]) {
        let now = std::time::Instant::now();
        if self.kill_at.last().is_some_and(|&t| now >= t) {
            self.kill_at.pop();
            self.killed = true;
            tracing::info!(
                "killing the archive (SIGKILL), down for {} s",
                self.down_for.as_secs_f64()
            );
            for a in archives.iter_mut() {
                a.kill();
            }
            self.down_until = Some(now + self.down_for);
        }
        if self.down_until.is_some_and(|t| now < t) || self.given_up.is_some() {
            return;
        }
        self.down_until = None;
        if self.killed {
            // The fleet's own kill is not a crash: restarted without a
            // count against the limit.
            self.killed = false;
            for a in archives.iter_mut() {
                if matches!(a.exited(), Ok(Some(_))) {
                    tracing::warn!("the archive was killed (fault injection); restarting it");
                    if let Err(e) = a.restart() {
                        tracing::error!("the archive could not restart: {e:#}");
                    }
                }
            }
            return;
        }
        for (a, supervision) in archives.iter_mut().zip(&mut self.supervision) {
            let status = match a.exited() {
                Ok(Some(status)) => status,
                Ok(None) => continue,
                Err(e) => {
                    tracing::warn!("watching the archive: {e:#}");
                    continue;
                }
            };
            match supervision.on_exit(Role::Archive, status.success(), &status.to_string(), now) {
                Some(Action::Restart { .. }) => {
                    tracing::warn!("the archive exited ({status}); restarting it");
                    if let Err(e) = a.restart() {
                        tracing::error!("the archive could not restart: {e:#}");
                    }
                }
                Some(Action::Fail { why, .. }) => {
                    tracing::error!("{why}; given up, see {}", a.log().display());
                    self.given_up = Some(format!("{why}; see {}", a.log().display()));
                }
                _ => {}
            }
        }
    }

    /// An error if an archive was given up.
    pub(crate) fn check(&self) -> Result<()> {
        match &self.given_up {
            Some(why) => anyhow::bail!("the fleet's archive was given up: {why}"),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn a_crash_looping_archive_is_given_up_after_the_restart_limit() {
        let dir = std::env::temp_dir().join(format!("colearn-fleet-watch-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // An "archive" that exits at once with a failure, every time.
        let mut archives = vec![
            Managed::spawn(
                "archive",
                Path::new("/bin/false"),
                &[],
                &dir.join("archive.log"),
                &[],
            )
            .unwrap(),
        ];
        let mut watch = ArchiveWatch::new(&[], 0.0, 1);
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        while watch.given_up.is_none() && std::time::Instant::now() < deadline {
            watch.tick(&mut archives);
            std::thread::sleep(Duration::from_millis(20));
        }
        let why = watch.check().unwrap_err().to_string();
        assert!(
            why.contains(&format!(
                "died (exit status: 1) {} times",
                live::MAX_RESTARTS
            )),
            "{why}"
        );
        // Given up: not restarted again.
        let pid = archives[0].pid();
        watch.tick(&mut archives);
        assert_eq!(archives[0].pid(), pid);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
