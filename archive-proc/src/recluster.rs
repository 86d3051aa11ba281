//! Re-clustering while the archive serves (issue 13, item 5): a worker
//! thread, off the upload path, clusters the stored episodes when enough
//! new interactions have arrived and hands each new adaptation system to
//! the serving loop, which publishes it. Uploads are answered by the serving
//! loop alone, so a clustering never delays one.
//!
//! The rule: the first system once any episode is stored, a new one
//! whenever at least `every_interactions` interactions (default 30, the
//! large-cluster threshold: about what it takes to change a cluster's
//! parameters) arrived since the last; the first clustering runs
//! `sweeps_first` sweeps from scratch, later ones `sweeps_more` incremental
//! sweeps from the last system (Fig. 17 uses 20; at a fleet's scale they
//! visit the new episodes and a bounded set of old ones, issue 29). The
//! worker keeps what it has read between clusterings
//! ([`crate::cluster::ClusterView`]): each one reads only the episodes
//! stored since the last and computes only their likelihood rows, which it
//! also appends to `likelihoods-REPR.rows` in the systems directory, so a
//! restarted archive recomputes none. Each system is saved as
//! `system-vN.sys` in its directory before it is published, so a restarted
//! archive republishes its latest and continues from it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam::channel::{Receiver, Sender};
use dynamics::{AdaptationSystem, Representation, artifact};

use crate::Archive;
use crate::cluster::{ClusterOptions, ClusterView, OfflineInputs};

/// How often the worker looks at the archive's interaction count when
/// nothing wakes it: the serving loop wakes it on every stored episode
/// ([`Worker::episode_stored`]), so this bounds only the delay after a
/// store fault or an archive written by another process.
pub const POLL: Duration = Duration::from_millis(500);
/// The worker's default nice value (and its likelihood threads'): below
/// the robots' processes, so on a machine they share a clustering takes the
/// CPU the control loops leave (issue 16), at the price of clustering less
/// often when they leave little; uploads are answered by the serving loop,
/// at normal priority.
pub const CLUSTERING_NICE: i32 = 10;

/// What the worker does.
#[derive(Clone, Debug)]
pub struct ReclusterConfig {
    /// The offline directory (kept repertoire, basis, priors).
    pub offline: PathBuf,
    /// Where the systems are saved.
    pub systems_dir: PathBuf,
    /// The representation.
    pub representation: Representation,
    /// New interactions that make a new clustering due.
    pub every_interactions: u64,
    /// Sweeps of the first clustering.
    pub sweeps_first: usize,
    /// Incremental sweeps of the later ones.
    pub sweeps_more: usize,
    /// Seed of every clustering.
    pub seed: u64,
    /// The worker's nice value (its likelihood threads inherit it);
    /// [`CLUSTERING_NICE`] by default.
    pub nice: i32,
    /// Threads for the likelihood tables.
    pub threads: usize,
    /// Split-merge proposals per incremental sweep (none by default).
    pub split_merge: usize,
}

impl ReclusterConfig {
    /// The worker's clustering from `from` (its last system; `None`: the
    /// first clustering, from scratch), not cancellable.
    pub fn options(&self, from: Option<AdaptationSystem>) -> ClusterOptions {
        let sweeps = if from.is_some() {
            self.sweeps_more
        } else {
            self.sweeps_first
        };
        ClusterOptions {
            representation: self.representation,
            gibbs: dpmm::GibbsConfig {
                sweeps,
                seed: self.seed,
                ..dpmm::GibbsConfig::default()
            },
            threads: self.threads,
            export_likelihoods: None,
            likelihood_rows: None,
            from,
            cancel: None,
            // A fleet's archive sweeps the new episodes and a bounded set
            // of old ones (issue 29); small archives are swept whole.
            visits: dpmm::Visits::incremental_with_split_merge(self.split_merge),
        }
    }
}

/// When a clustering is due.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trigger {
    /// Interactions clustered last time (`None`: never).
    pub clustered: Option<u64>,
    /// The rule's threshold.
    pub every: u64,
}

impl Trigger {
    /// Whether a clustering is due with `stored` interactions in the archive.
    pub fn due(&self, stored: u64) -> bool {
        match self.clustered {
            None => stored > 0,
            Some(done) => stored >= done.saturating_add(self.every.max(1)),
        }
    }
}

/// The interactions a system clustered: what the trigger counts from when
/// the worker continues from it.
pub fn clustered_by(system: &AdaptationSystem) -> u64 {
    system
        .clusters
        .iter()
        .map(|c| u64::from(c.interactions))
        .sum()
}

/// Where an archive's clustering stands, read from its files: the newest
/// saved system and the interactions stored. A supervisor uses it to wait
/// for the clustering to catch up (`colearn fleet` does at its end).
#[derive(Clone, Debug)]
pub struct ClusteringState {
    /// The newest saved system, if any.
    pub latest: Option<AdaptationSystem>,
    /// Interactions in the archive.
    pub stored: u64,
}

impl ClusteringState {
    /// Reads the state of the archive `db` whose systems are in `systems_dir`.
    pub fn read(db: &Path, systems_dir: &Path) -> anyhow::Result<Self> {
        let stored = Archive::open_existing(db)?.interaction_count()?;
        Ok(Self {
            latest: latest_system(systems_dir).map(|(s, _)| s),
            stored,
        })
    }

    /// Whether the worker, by its rule with threshold `every`, has a
    /// clustering due (so the newest system is not the last one yet).
    pub fn due(&self, every: u64) -> bool {
        Trigger {
            clustered: self.latest.as_ref().map(clustered_by),
            every,
        }
        .due(self.stored)
    }
}

/// A running worker.
#[derive(Debug)]
pub struct Worker {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
    systems: Receiver<(AdaptationSystem, Vec<u8>)>,
    wake: Sender<()>,
}

impl Worker {
    /// Tells the worker an episode was stored, so that a clustering it
    /// makes due starts now rather than at the next [`POLL`]: with episodes
    /// shorter than the poll, a robot would otherwise start its next
    /// episodes before the system their predecessors made due.
    pub fn episode_stored(&self) {
        // Full or gone: the worker is awake or stopping either way.
        let _ = self.wake.try_send(());
    }

    /// The systems made since the last call (the latest last).
    pub fn new_systems(&self) -> Vec<(AdaptationSystem, Vec<u8>)> {
        self.systems.try_iter().collect()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.wake.try_send(());
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The latest saved system in `dir` (highest version), if any.
pub fn latest_system(dir: &Path) -> Option<(AdaptationSystem, Vec<u8>)> {
    let mut best: Option<(AdaptationSystem, Vec<u8>)> = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "sys") {
            continue;
        }
        match std::fs::read(&path)
            .map_err(|e| e.to_string())
            .and_then(|b| {
                artifact::decode::<AdaptationSystem>(&b, &path)
                    .map(|s| (s, b))
                    .map_err(|e| e.to_string())
            }) {
            Ok((s, b)) if best.as_ref().is_none_or(|(x, _)| s.version > x.version) => {
                best = Some((s, b));
            }
            Ok(_) => {}
            Err(reason) => {
                tracing::warn!(file = %path.display(), %reason, "ignoring a saved system")
            }
        }
    }
    best
}

/// Where `archive-proc serve` keeps the systems of the archive `db` unless
/// told otherwise: `DB.systems` beside it.
pub fn default_systems_dir(db: &Path) -> PathBuf {
    let mut name = db.as_os_str().to_os_string();
    name.push(".systems");
    PathBuf::from(name)
}

/// What the worker logs when a clustering fails (and it waits for more
/// data): a supervisor waiting for a system can tell it will not come.
pub const CLUSTERING_FAILED: &str = "clustering failed";

/// The file of system `version` in the systems directory `dir`.
pub fn system_file(dir: &Path, version: u64) -> PathBuf {
    dir.join(format!("system-v{version}.sys"))
}

/// Starts the worker on the archive at `db`.
pub fn spawn(db: PathBuf, config: ReclusterConfig) -> anyhow::Result<Worker> {
    let inputs = OfflineInputs::load(&config.offline)?;
    std::fs::create_dir_all(&config.systems_dir)?;
    let (tx, rx): (Sender<_>, Receiver<_>) = crossbeam::channel::unbounded();
    // One pending wake-up is enough: the worker counts what is stored.
    let (wake, woken) = crossbeam::channel::bounded(1);
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let handle = std::thread::Builder::new()
        .name("recluster".into())
        .spawn(move || {
            if let Err(e) = ipc_ports::cpu::lower_this_thread(config.nice) {
                tracing::warn!(error = %e, "cannot lower the clustering's priority");
            }
            if let Err(e) = work(&db, &config, &inputs, &tx, &woken, &flag) {
                tracing::error!(error = %format!("{e:#}"), "the clustering worker stopped");
            }
        })?;
    Ok(Worker {
        stop,
        handle: Some(handle),
        systems: rx,
        wake,
    })
}

fn work(
    db: &Path,
    config: &ReclusterConfig,
    inputs: &OfflineInputs,
    tx: &Sender<(AdaptationSystem, Vec<u8>)>,
    woken: &Receiver<()>,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<()> {
    let archive = Archive::open_existing(db)?;
    // The episodes read so far and their likelihood rows, kept between
    // clusterings; the rows also persisted, so a restart recomputes none.
    let rows = crate::likelihood_rows::rows_file(&config.systems_dir, config.representation);
    let mut view = match ClusterView::new(inputs, config.representation, Some(&rows)) {
        Ok(v) => v,
        Err(e) => {
            // Without the file every row is computed again after a
            // restart: slower, never wrong.
            tracing::warn!(error = %format!("{e:#}"), file = %rows.display(), "the likelihood rows cannot be kept");
            ClusterView::new(inputs, config.representation, None)?
        }
    };
    // A saved system of other inputs (offline artifacts rebuilt, another
    // representation) is neither republished nor continued from.
    let mut last = latest_system(&config.systems_dir).filter(|(s, _)| {
        let fits = s.representation == config.representation
            && s.check_inputs(&inputs.system_inputs()).is_ok();
        if !fits {
            tracing::warn!(
                version = s.version,
                "the latest saved system belongs to other offline inputs; clustering afresh"
            );
        }
        fits
    });
    if let Some(s) = &last {
        tracing::info!(
            version = s.0.version,
            "republishing the latest adaptation system"
        );
        let _ = tx.send(s.clone());
    }
    let mut trigger = Trigger {
        clustered: last.as_ref().map(|(s, _)| clustered_by(s)),
        every: config.every_interactions,
    };
    while !stop.load(Ordering::Relaxed) {
        // A store fault is logged and retried: serving goes on regardless.
        let stored = match archive.interaction_count() {
            Ok(n) => n,
            Err(e) => {
                tracing::warn!(error = %e, "counting the archive's interactions failed");
                std::thread::sleep(POLL);
                continue;
            }
        };
        if !trigger.due(stored) {
            // Woken by a store, or after POLL; stop is checked either way.
            let _ = woken.recv_timeout(POLL);
            continue;
        }
        let mut options = config.options(last.as_ref().map(|(s, _)| s.clone()));
        // Shutting down stops the sweeps, not waits for them.
        options.cancel = Some(stop.clone());
        let started = std::time::Instant::now();
        let made = view
            .refresh(&archive, inputs, config.threads)
            .and_then(|refreshed| {
                tracing::debug!(?refreshed, "episodes read");
                view.cluster(inputs, &options)
            });
        match made {
            // Cut short by shutdown: not a system to hand out.
            _ if stop.load(Ordering::Relaxed) => return Ok(()),
            Ok(outcome) => {
                let path = system_file(&config.systems_dir, outcome.system.version);
                let saved = artifact::save(&outcome.system, &path)
                    .map_err(anyhow::Error::from)
                    .and_then(|()| Ok(std::fs::read(&path)?));
                let bytes = match saved {
                    Ok(b) => b,
                    Err(e) => {
                        // Not published unsaved: a restart must find what
                        // the robots were given. Retried after more data.
                        tracing::warn!(error = %format!("{e:#}"), file = %path.display(), "saving a system failed");
                        trigger.clustered = Some(stored);
                        continue;
                    }
                };
                tracing::info!(
                    version = outcome.system.version,
                    episodes = outcome.episodes.len(),
                    clusters = outcome.system.clusters.len(),
                    seconds = started.elapsed().as_secs_f64(),
                    "adaptation system made"
                );
                trigger.clustered = Some(stored);
                last = Some((outcome.system.clone(), bytes.clone()));
                if tx.send((outcome.system, bytes)).is_err() {
                    return Ok(());
                }
            }
            Err(e) => {
                // Logged and retried after more data: a clustering that
                // fails (no usable episode yet, say) must not stop serving.
                tracing::warn!(error = %format!("{e:#}"), "{CLUSTERING_FAILED}");
                trigger.clustered = Some(stored);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_system_comes_with_the_first_episode_then_every_n_interactions() {
        let mut t = Trigger {
            clustered: None,
            every: 30,
        };
        assert!(!t.due(0));
        assert!(t.due(7));
        t.clustered = Some(7);
        assert!(!t.due(36));
        assert!(t.due(37));
    }
}
