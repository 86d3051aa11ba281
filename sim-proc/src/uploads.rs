//! The robot's episode uploads in the live pipeline: each finished episode
//! goes to the [`Spool`] first, then to the archive through an
//! [`Uploader`], which resends it until the archive answers; only then does
//! its spool file go. Episodes left in the spool by an earlier run are
//! uploaded first.
//!
//! [`UploadWorker`] does all of it on a thread of its own: spool writes are
//! synced to disk and removals touch the file system, which is slow next to
//! a hop of the control loop, and none of that may sit in the loop (done
//! there, it multiplied the command hop's tail latency; figures in
//! `docs/measurements.md`).

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

use crossbeam::channel::{self, select};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use dynamics::{EpisodeId, RepertoireId};
use ipc_ports::Ports;
use ipc_ports::upload::{UploadAnswer, Uploader};
use ipc_types::{ServiceNames, UploadOutcome};

use crate::spool::Spool;
use crate::world::{EpisodeRecord, RecordError};

/// How the robot uploads its episodes.
#[derive(Clone, Debug)]
pub struct UploadConfig {
    /// The spool directory.
    pub spool: PathBuf,
    /// The session field of this run's episode ids ([`EpisodeId::new`]): it
    /// must differ between runs of one robot that share an archive.
    pub session: u32,
    /// This process resumes a run (see [`crate::journal`]): `session` is
    /// the run's own and its episodes in the spool are this run's, to be
    /// uploaded under the same ids, not moved past.
    pub resumed: bool,
    /// How long the robot waits, after its last episode, for the archive to
    /// answer what is still unanswered; what is left stays in the spool.
    pub final_wait: Duration,
    /// Where to write one CSV row per answered episode.
    pub log: Option<PathBuf>,
    /// CPUs of the upload thread (empty: the process's own): off the
    /// control loop's CPU.
    pub cpus: Vec<usize>,
}

/// How often the upload thread looks for answers and resends.
const UPLOAD_POLL: Duration = Duration::from_millis(10);

/// What the upload thread did, when it is done.
#[derive(Clone, Debug, PartialEq)]
pub struct UploadReport {
    /// The answered episodes.
    pub answered: Vec<UploadRow>,
    /// Episodes left unanswered in the spool.
    pub left: usize,
}

/// The robot's uploads on a thread of their own (see the module docs).
#[derive(Debug)]
pub struct UploadWorker {
    episodes: Option<channel::Sender<(u64, EpisodeRecord, u64)>>,
    thread: Option<JoinHandle<Result<UploadReport>>>,
    stop_now: std::sync::Arc<std::sync::atomic::AtomicBool>,
    session: u32,
}

impl UploadWorker {
    /// Starts the thread: its own iceoryx2 node for `names`, the spool, and
    /// the upload of what an earlier run left. Returns once it is set up.
    pub fn start(
        names: ServiceNames,
        config: UploadConfig,
        repertoire: RepertoireId,
    ) -> Result<Self> {
        let (episodes, inbox) = channel::unbounded::<(u64, EpisodeRecord, u64)>();
        let (ready, started) = mpsc::sync_channel::<Result<u32>>(1);
        let stop_now = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop_requested = stop_now.clone();
        // The thread logs as the process does (role and robot on each line).
        let span = tracing::Span::current();
        let thread = std::thread::Builder::new()
            .name("uploads".into())
            .spawn(move || -> Result<UploadReport> {
                let _span = span.entered();
                let stop_now = stop_requested;
                if let Err(e) = ipc_ports::cpu::pin(0, &config.cpus) {
                    tracing::warn!(
                        "cannot pin the upload thread to CPU {:?} ({e})",
                        config.cpus
                    );
                }
                let set_up = Ports::new(names)
                    .map_err(anyhow::Error::from)
                    .and_then(|ports| {
                        RobotUploads::start(&ports, &config, repertoire).map(|u| (ports, u))
                    });
                let (_ports, mut uploads) = match set_up {
                    Ok(x) => {
                        let _ = ready.send(Ok(x.1.session));
                        x
                    }
                    Err(e) => {
                        let message = format!("{e:#}");
                        let _ = ready.send(Err(e));
                        anyhow::bail!(message);
                    }
                };
                // Woken by a finished episode or by the tick that resends
                // and collects answers, whichever comes first.
                let ticks = channel::tick(UPLOAD_POLL);
                loop {
                    // A fault with one episode or one poll is logged, not
                    // fatal: the thread goes on with the others.
                    select! {
                        recv(inbox) -> episode => match episode {
                            Ok((index, record, recorded_at_ms)) => {
                                if let Err(e) = uploads.finish_episode(index, &record, recorded_at_ms) {
                                    tracing::error!("episode {index}: {e:#}");
                                }
                            }
                            Err(_) => break, // the robot is done
                        },
                        recv(ticks) -> _ => {}
                    }
                    if let Err(e) = uploads.poll() {
                        tracing::error!("uploads: {e:#}");
                    }
                }
                let wait = if stop_now.load(std::sync::atomic::Ordering::Relaxed) {
                    Duration::ZERO
                } else {
                    config.final_wait
                };
                let left = uploads.finish(wait)?;
                if let Some(path) = &config.log {
                    uploads.write_log(path)?;
                }
                Ok(UploadReport {
                    answered: uploads.rows().to_vec(),
                    left,
                })
            })
            .context("cannot start the upload thread")?;
        let session = started
            .recv()
            .context("the upload thread died while starting")??;
        Ok(Self {
            episodes: Some(episodes),
            thread: Some(thread),
            stop_now,
            session,
        })
    }

    /// The session this run's episodes are uploaded under: the configured
    /// one, or past the sessions still waiting in the spool (see
    /// [`RobotUploads::start`]). A journal must record this one.
    pub fn session(&self) -> u32 {
        self.session
    }

    /// Hands the `index`-th episode of the run, stamped `recorded_at_ms`, to
    /// the thread.
    pub fn finish_episode(
        &self,
        index: u64,
        record: EpisodeRecord,
        recorded_at_ms: u64,
    ) -> Result<()> {
        self.episodes
            .as_ref()
            .context("the upload thread is finished")?
            .send((index, record, recorded_at_ms))
            .map_err(|_| anyhow::anyhow!("the upload thread stopped; see the errors above"))
    }

    /// Waits for the thread to upload what it holds (at most the configured
    /// final wait, or not at all if `now`) and returns its report.
    pub fn finish(mut self, now: bool) -> Result<UploadReport> {
        self.stop_now
            .store(now, std::sync::atomic::Ordering::Relaxed);
        drop(self.episodes.take());
        let thread = self
            .thread
            .take()
            .context("the upload thread is finished")?;
        thread
            .join()
            .map_err(|_| anyhow::anyhow!("the upload thread panicked"))?
    }
}

/// The default session: seconds since the Unix epoch, so runs of a robot
/// started at least a second apart do not share an id (until 2106); a
/// session still found in the spool is moved past (see
/// [`RobotUploads::start`]).
pub fn default_session() -> u32 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as u32)
}

/// Now, in milliseconds since the Unix epoch: an episode's upload stamp.
pub fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// One row of the upload log.
#[derive(Clone, Debug, PartialEq)]
pub struct UploadRow {
    /// The episode.
    pub id: EpisodeId,
    /// Its final outcome.
    pub outcome: UploadOutcome,
    /// Requests sent.
    pub attempts: u32,
    /// From the first request to the answer.
    pub waited: Duration,
}

/// A robot's uploads: spool plus uploader.
#[derive(Debug)]
pub struct RobotUploads {
    uploader: Uploader,
    spool: Spool,
    session: u32,
    robot: u32,
    repertoire: RepertoireId,
    answers: Vec<UploadAnswer>,
    rows: Vec<UploadRow>,
}

impl RobotUploads {
    /// Opens the spool and queues what an earlier run left in it.
    pub fn start(ports: &Ports, config: &UploadConfig, repertoire: RepertoireId) -> Result<Self> {
        let spool = Spool::open(&config.spool)?;
        let mut uploader = Uploader::new(ports)?;
        let (left, corrupt) = spool.waiting()?;
        for path in corrupt {
            tracing::warn!(
                "{} does not decode; set aside, not uploaded",
                path.display()
            );
        }
        if !left.is_empty() {
            tracing::info!(
                "uploading {} episode(s) an earlier run left in {}",
                left.len(),
                spool.dir().display()
            );
        }
        let robot = ports.names().robot_id();
        // This run's ids must not be those of episodes still in the spool
        // (a run started within the same second, or a repeated --session):
        // one would replace the other's file.
        let mut session = config.session;
        if config.resumed {
            tracing::info!("resuming the run's uploads under session {session}");
        } else if let Some(newest) = left
            .iter()
            .filter(|e| e.id.robot() == robot)
            .map(|e| e.id.session())
            .max()
            .filter(|&s| s >= session)
        {
            session = newest
                .checked_add(1)
                .context("episode sessions exhausted")?;
            tracing::warn!(
                "session {} is in use in the spool; this run's episodes are session {session}",
                config.session
            );
        }
        for e in left {
            let bytes = postcard::to_allocvec(&e).context("cannot encode a spooled episode")?;
            uploader.submit(e.id.0, e.id.sequence(), bytes);
        }
        Ok(Self {
            uploader,
            spool,
            session,
            robot,
            repertoire,
            answers: Vec::new(),
            rows: Vec::new(),
        })
    }

    /// Spools the `index`-th episode of the run, stamped `recorded_at_ms`,
    /// and queues its upload.
    pub fn finish_episode(
        &mut self,
        index: u64,
        record: &EpisodeRecord,
        recorded_at_ms: u64,
    ) -> Result<()> {
        let id = EpisodeId::new(self.robot, self.session, index);
        let episode = match record.to_episode(id, self.repertoire, recorded_at_ms) {
            Ok(e) => e,
            Err(RecordError::Empty) => return Ok(()), // nothing to upload
            Err(e) => return Err(e).with_context(|| format!("episode {id}")),
        };
        // Uploaded even if the spool cannot take it (a full disk): it is
        // then only in memory until answered, which the log says.
        if let Err(e) = self.spool.keep(&episode) {
            tracing::error!("episode {id} not spooled ({e:#}); uploading it from memory");
        }
        let bytes = postcard::to_allocvec(&episode).context("cannot encode an episode")?;
        self.uploader.submit(id.0, index, bytes);
        self.poll()
    }

    /// Sends, resends and collects answers; never blocks.
    pub fn poll(&mut self) -> Result<()> {
        self.uploader.poll(&mut self.answers)?;
        for a in self.answers.drain(..) {
            let id = EpisodeId(a.id);
            match a.outcome {
                o if o.is_stored() => self.spool.forget(id)?,
                UploadOutcome::Rejected => {
                    let path = self.spool.set_aside(id)?;
                    tracing::warn!(
                        "the archive refused episode {id}; kept as {} (see the archive's log)",
                        path.display()
                    );
                }
                _ => continue, // RetryLater is not final; the uploader keeps it
            }
            self.rows.push(UploadRow {
                id,
                outcome: a.outcome,
                attempts: a.attempts,
                waited: a.waited,
            });
        }
        Ok(())
    }

    /// Episodes not yet answered.
    pub fn pending(&self) -> usize {
        self.uploader.pending()
    }

    /// Waits up to `wait` for the answers still due; returns how many
    /// episodes are left unanswered (they stay in the spool).
    pub fn finish(&mut self, wait: Duration) -> Result<usize> {
        let start = Instant::now();
        if self.pending() > 0 {
            tracing::info!(
                "waiting up to {wait:?} for the archive to answer {} upload(s)",
                self.pending()
            );
        }
        while self.pending() > 0 && start.elapsed() < wait {
            self.poll()?;
            std::thread::sleep(Duration::from_millis(5));
        }
        let left = self.pending();
        if left > 0 {
            tracing::warn!(
                "{left} episode(s) not answered by the archive; they stay in {} and go first next time",
                self.spool.dir().display()
            );
        }
        Ok(left)
    }

    /// The answered episodes so far.
    pub fn rows(&self) -> &[UploadRow] {
        &self.rows
    }

    /// Writes `episode_id,outcome,attempts,waited_ms` rows to `path`.
    pub fn write_log(&self, path: &Path) -> Result<()> {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        );
        writeln!(out, "episode_id,outcome,attempts,waited_ms")?;
        for r in &self.rows {
            writeln!(
                out,
                "{},{},{},{:.3}",
                r.id,
                r.outcome.name(),
                r.attempts,
                r.waited.as_secs_f64() * 1e3
            )?;
        }
        out.flush()?;
        Ok(())
    }
}
