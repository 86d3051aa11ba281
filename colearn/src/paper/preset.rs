//! What a paper run is: its preset (how big) and where each of its files
//! goes inside its folder.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dynamics::Representation;

/// How big a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PaperPreset {
    /// Minutes on 2 cores: the quick MAP-Elites repertoire (512 + 100 x 128
    /// evaluations) and the offline chain's quick preset (10 basis
    /// environments, 32 x 32 prior samples); the experiments at the paper's
    /// sizes (100 repetitions, 100 starts).
    Quick,
    /// The paper's sizes throughout (4000 MAP-Elites iterations, 30 basis
    /// environments, 128 x 64 prior samples): hours on 2 cores; resumable.
    Paper,
}

impl PaperPreset {
    pub(crate) fn map_elites(self) -> map_elites::Preset {
        match self {
            Self::Quick => map_elites::Preset::Quick,
            Self::Paper => map_elites::Preset::Paper,
        }
    }

    pub(crate) fn offline(self) -> offline::Preset {
        match self {
            Self::Quick => offline::Preset::Quick,
            Self::Paper => offline::Preset::Paper,
        }
    }

    /// The preset's name in paths and the index.
    pub fn name(self) -> &'static str {
        match self {
            Self::Quick => "quick",
            Self::Paper => "paper",
        }
    }
}

/// The paths of a paper run inside its folder.
#[derive(Clone, Debug)]
pub struct PaperPaths {
    /// The folder.
    pub dir: PathBuf,
    /// The MAP-Elites repertoire.
    pub repertoire: PathBuf,
    /// The offline chain's folder.
    pub offline: PathBuf,
    /// Table I's archive.
    pub archive: PathBuf,
    /// The adaptation systems and their reports.
    pub systems: PathBuf,
    /// The dynamics experiment's folder (Fig. 14-17).
    pub dynamics: PathBuf,
    /// Table II's folder (Fig. 18-19).
    pub table2: PathBuf,
    /// Every figure, named figNN.png.
    pub figures: PathBuf,
}

impl PaperPaths {
    /// The layout under `dir`; `repertoire` overrides the built one.
    pub fn in_dir(dir: &Path, repertoire: Option<&Path>) -> Self {
        Self {
            dir: dir.to_path_buf(),
            repertoire: repertoire.map_or_else(|| dir.join("repertoire.rep"), Path::to_path_buf),
            offline: dir.join("offline"),
            archive: dir.join("table1.db"),
            systems: dir.join("systems"),
            dynamics: dir.join("dynamics"),
            table2: dir.join("table2"),
            figures: dir.join("figures"),
        }
    }

    /// The adaptation system of `representation`.
    pub fn system(&self, representation: Representation) -> PathBuf {
        self.systems
            .join(format!("{}.sys", representation.short_name()))
    }

    /// The report folder of the system of `representation`.
    pub fn report(&self, representation: Representation) -> PathBuf {
        self.systems
            .join(format!("{}.report", representation.short_name()))
    }

    /// Figure `n`'s file in the figures folder.
    pub fn figure(&self, n: u32) -> PathBuf {
        self.figures.join(figure_name(n))
    }

    /// Copies the figures `numbers` that a stage drew in `dir` into the
    /// figures folder.
    pub(crate) fn take_figures(
        &self,
        dir: &Path,
        numbers: std::ops::RangeInclusive<u32>,
    ) -> Result<()> {
        numbers
            .into_iter()
            .try_for_each(|n| copy(&dir.join(figure_name(n)), &self.figure(n)))
    }
}

/// `figNN.png`, the name every stage gives figure `n` (Fig. 8 is
/// `fig08.png`).
pub(crate) fn figure_name(n: u32) -> String {
    format!("fig{n:02}.png")
}

/// Copies `from` to `to`, naming both in the error.
pub(crate) fn copy(from: &Path, to: &Path) -> Result<()> {
    std::fs::copy(from, to)
        .map(|_| ())
        .with_context(|| format!("copying {} to {}", from.display(), to.display()))
}
