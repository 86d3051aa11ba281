//! What a fleet run gives back: each robot's episodes and each archive's
//! end, read by the report.

use std::path::{Path, PathBuf};

use anyhow::Result;
use sim_proc::world::EpisodeRecord;

/// One robot's part in a fleet run.
#[derive(Clone, Debug)]
pub struct RobotRun {
    /// Where its records, logs and per-step timings are.
    pub dir: PathBuf,
    /// Its id.
    pub robot: u32,
    /// The seed of the fleet run it was in.
    pub seed: u64,
    /// Its environment's name (in the fleet's scenario).
    pub environment: String,
    /// Whether a leg is damaged there.
    pub damaged: bool,
    /// Its episodes, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// Per episode (in order), the adaptation-system version behind its
    /// tables (`None`: no system yet, RTE).
    pub versions: Vec<Option<u64>>,
    /// Its processes the supervisor restarted, as (role, robot states seen
    /// by then).
    pub restarts: Vec<(&'static str, usize)>,
}

/// An archive at the end of a fleet run: where its clustering stood.
#[derive(Clone, Debug)]
pub struct ArchiveEnd {
    /// The archive.
    pub db: PathBuf,
    /// Its newest system and the interactions stored.
    pub state: archive_proc::recluster::ClusteringState,
    /// Whether no clustering was due any more (the worker's rule).
    pub caught_up: bool,
}

impl ArchiveEnd {
    pub(crate) fn read(db: &Path, every: u64) -> Result<Self> {
        let state = archive_proc::recluster::ClusteringState::read(
            db,
            &archive_proc::recluster::default_systems_dir(db),
        )?;
        Ok(Self {
            db: db.to_path_buf(),
            caught_up: !state.due(every),
            state,
        })
    }

    /// One line for the report.
    pub fn describe(&self) -> String {
        let name = self.db.display();
        match &self.state.latest {
            Some(s) => format!(
                "{name}: newest adaptation system v{} ({} episodes, {} clusters) clustered {} of {} stored interactions{}",
                s.version,
                s.assignment.len(),
                s.clusters.len(),
                archive_proc::recluster::clustered_by(s),
                self.state.stored,
                if self.caught_up {
                    ""
                } else {
                    "; a clustering was still due when the fleet stopped"
                }
            ),
            None => format!(
                "{name}: no adaptation system ({} interactions stored)",
                self.state.stored
            ),
        }
    }
}

/// One way of a fleet run (sharing on or off).
#[derive(Clone, Debug)]
pub struct WayRun {
    /// Whether the robots shared one archive.
    pub share: bool,
    /// The robots.
    pub robots: Vec<RobotRun>,
    /// Its archives at the end (one with sharing, one per robot without).
    pub archives: Vec<ArchiveEnd>,
}

/// What a fleet run gives back.
#[derive(Debug)]
pub struct FleetOutcome {
    /// Each way's robots and archives (sharing on, then off).
    pub runs: Vec<WayRun>,
    /// The report written to `OUT/fleet.md`.
    pub report: String,
}
