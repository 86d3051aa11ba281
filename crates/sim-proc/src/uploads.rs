//! The robot's episode uploads in the live pipeline: each finished episode
//! goes to the [`Spool`] first, then to the archive through an
//! [`Uploader`], which resends it until the archive answers; only then does
//! its spool file go. Episodes left in the spool by an earlier run are
//! uploaded first.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use dynamics::{EpisodeId, RepertoireId};
use ipc_ports::Ports;
use ipc_ports::upload::{UploadAnswer, Uploader};
use ipc_types::UploadOutcome;

use crate::spool::Spool;
use crate::world::EpisodeRecord;

/// How the robot uploads its episodes.
#[derive(Clone, Debug)]
pub struct UploadConfig {
    /// The spool directory.
    pub spool: PathBuf,
    /// The session field of this run's episode ids ([`EpisodeId::new`]): it
    /// must differ between runs of one robot that share an archive.
    pub session: u32,
    /// How long the robot waits, after its last episode, for the archive to
    /// answer what is still unanswered; what is left stays in the spool.
    pub final_wait: Duration,
    /// Where to write one CSV row per answered episode.
    pub log: Option<PathBuf>,
}

/// The default session: seconds since the Unix epoch, so runs of a robot
/// started at least a second apart never share an id (until 2106).
pub fn default_session() -> u32 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as u32)
}

fn unix_ms() -> u64 {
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
            eprintln!(
                "sim-proc: {} does not decode; set aside, not uploaded",
                path.display()
            );
        }
        if !left.is_empty() {
            eprintln!(
                "sim-proc: uploading {} episode(s) an earlier run left in {}",
                left.len(),
                spool.dir().display()
            );
        }
        for e in left {
            let bytes = postcard::to_allocvec(&e).context("cannot encode a spooled episode")?;
            uploader.submit(e.id.0, e.id.sequence(), bytes);
        }
        Ok(Self {
            uploader,
            spool,
            session: config.session,
            robot: ports.names().robot_id(),
            repertoire,
            answers: Vec::new(),
            rows: Vec::new(),
        })
    }

    /// Spools the `index`-th episode of the run and queues its upload.
    pub fn finish_episode(&mut self, index: u64, record: &EpisodeRecord) -> Result<()> {
        let id = EpisodeId::new(self.robot, self.session, index);
        let Some(episode) = record.to_episode(id, self.repertoire, unix_ms()) else {
            return Ok(()); // no step, nothing to upload
        };
        self.spool.keep(&episode)?;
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
                    eprintln!(
                        "sim-proc: the archive refused episode {id}; kept as {} (see the archive's log)",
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
            eprintln!(
                "sim-proc: waiting up to {wait:?} for the archive to answer {} upload(s)",
                self.pending()
            );
        }
        while self.pending() > 0 && start.elapsed() < wait {
            self.poll()?;
            std::thread::sleep(Duration::from_millis(5));
        }
        let left = self.pending();
        if left > 0 {
            eprintln!(
                "sim-proc: {left} episode(s) not answered by the archive; they stay in {} and go first next time",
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
