//! The adaptation system (Sec. IV-D/E; Eq. 51): what the archive's clustering
//! hands the robots. Each kept cluster's size and GP parameters per output,
//! the concentration alpha, and the ids of the artifacts it belongs to.

use serde::{Deserialize, Serialize};

use crate::artifact::{Artifact, ArtifactKind};
use crate::episode::{EpisodeId, RepertoireId};
use crate::priors::GpParams;
use crate::representation::Representation;

/// One cluster of episodes and its GP per output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterModel {
    /// Episodes in the cluster (n_j of Eq. 53).
    pub episodes: u32,
    /// Interactions in those episodes.
    pub interactions: u32,
    /// Whether `params` were refitted to the cluster's episodes (a large
    /// cluster, Eq. 46/51) or are its most likely prior sample's.
    pub refitted: bool,
    /// The prior sample that best explains the cluster's episodes.
    pub prior_sample: u32,
    /// The GP parameters per output of the representation.
    pub params: Vec<GpParams>,
}

/// An adaptation system.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptationSystem {
    /// Increases with every clustering of one archive.
    pub version: u64,
    /// The representation its GPs model.
    pub representation: Representation,
    /// The CRP concentration (Eq. 13, 53).
    pub alpha: f64,
    /// The kept repertoire whose gait indices the episodes use.
    pub kept_repertoire: RepertoireId,
    /// The distortion basis ([`crate::artifact::content_id`]).
    pub basis: u64,
    /// The prior samples ([`crate::artifact::content_id`]).
    pub priors: u64,
    /// Episodes of this many interactions or more make a cluster large.
    pub large_threshold: u32,
    /// The clusters (every cluster of the configuration: none is discarded
    /// today, though Sec. IV-E allows dropping very small ones).
    pub clusters: Vec<ClusterModel>,
    /// Every clustered episode and its cluster (an index into `clusters`;
    /// `u32::MAX` is reserved for an episode of a dropped cluster, which
    /// incremental clustering places afresh): where incremental clustering
    /// starts from.
    pub assignment: Vec<(EpisodeId, u32)>,
    /// Log posterior (Eq. 16) of the configuration.
    pub log_posterior: f64,
    /// Gibbs sweeps run to find it, over every clustering of this lineage.
    pub sweeps: u32,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Artifact for AdaptationSystem {
    const KIND: ArtifactKind = ArtifactKind::AdaptationSystem;
    /// Version 2: the fields of [`AdaptationSystem`] in order, the noise
    /// variances calibrated and relative to the displacement noise scale
    /// (version 1's were the raw fits over sigma^2 I, which a mixture
    /// learner would now misread).
    const FORMAT_VERSION: u32 = 2;

    fn validate(&self) -> Result<(), String> {
        let outputs = self.representation.dimension();
        // Every cluster's parameters over the same basis dimensions.
        let dims = self
            .clusters
            .first()
            .and_then(|c| c.params.first())
            .map_or(0, |p| p.weights.len());
        for (j, c) in self.clusters.iter().enumerate() {
            if c.params.len() != outputs {
                return Err(format!(
                    "cluster {j} has {} outputs, expected {outputs}",
                    c.params.len()
                ));
            }
            for p in &c.params {
                p.check(dims).map_err(|r| format!("cluster {j}: {r}"))?;
            }
        }
        if !(self.alpha.is_finite() && self.alpha > 0.0) {
            return Err(format!("alpha {} is not positive", self.alpha));
        }
        let n = self.clusters.len() as u32;
        if let Some((id, c)) = self
            .assignment
            .iter()
            .find(|(_, c)| *c >= n && *c != u32::MAX)
        {
            return Err(format!("episode {id} is in cluster {c} of {n}"));
        }
        Ok(())
    }
}
