//! The checkpoint of a MAP-Elites run: its settings, how far it got, and the
//! archive so far, as a versioned artifact file.

use std::path::Path;

use dynamics::{Artifact, ArtifactError, ArtifactKind, Repertoire};
use serde::{Deserialize, Serialize};

use crate::MapElitesConfig;

/// Everything needed to continue a run exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapElitesCheckpoint {
    /// The settings of the run.
    pub config: MapElitesConfig,
    /// Iterations completed.
    pub iterations_done: usize,
    /// Evaluations so far.
    pub evaluations: u64,
    /// Evaluations that failed so far.
    pub failed_evaluations: u64,
    /// The archive after `iterations_done` iterations.
    pub repertoire: Repertoire,
}

impl Artifact for MapElitesCheckpoint {
    const KIND: ArtifactKind = ArtifactKind::MapElitesCheckpoint;
    /// Version 2: the repertoire's gaits gained their (optional) baseline.
    const FORMAT_VERSION: u32 = 2;

    fn validate(&self) -> Result<(), String> {
        self.repertoire.validate().map_err(|e| e.to_string())?;
        self.config.validate()
    }
}

impl MapElitesCheckpoint {
    /// Writes the checkpoint atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ArtifactError> {
        dynamics::artifact::save(self, path)
    }

    /// Reads and checks a checkpoint.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ArtifactError> {
        dynamics::artifact::load(path)
    }
}
