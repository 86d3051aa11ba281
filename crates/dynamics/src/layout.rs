//! Where the offline chain keeps its artifacts in its directory: one
//! layout, read by every consumer (the clustering, the experiments).

use std::path::{Path, PathBuf};

/// Where the chain keeps its artifacts in its directory.
#[derive(Clone, Debug)]
pub struct OfflinePaths {
    /// The repertoire with its baselines.
    pub repertoire: PathBuf,
    /// The outcomes in the basis environments.
    pub distortions: PathBuf,
    /// The distortion basis.
    pub basis: PathBuf,
    /// The kept repertoire (the gaits every model shares).
    pub kept: PathBuf,
    /// The prior samples.
    pub priors: PathBuf,
    /// The held-out test's table.
    pub heldout: PathBuf,
    /// Fig. 8-11.
    pub figures: PathBuf,
}

impl OfflinePaths {
    /// The paths in `dir`.
    pub fn in_dir(dir: &Path) -> Self {
        Self {
            repertoire: dir.join("repertoire.rep"),
            distortions: dir.join("distortions.dist"),
            basis: dir.join("basis.basis"),
            kept: dir.join("kept.rep"),
            priors: dir.join("priors.prior"),
            heldout: dir.join("heldout.csv"),
            figures: dir.join("figures"),
        }
    }
}
