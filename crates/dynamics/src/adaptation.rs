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

/// The offline inputs a system is made from, by content: the kept
/// repertoire, the basis and the prior samples. A system belongs to the
/// inputs it was clustered over and to no others.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SystemInputs {
    /// The kept repertoire's id.
    pub kept_repertoire: RepertoireId,
    /// The basis's content id.
    pub basis: u64,
    /// The prior samples' content id.
    pub priors: u64,
}

/// Why a system does not belong to some offline inputs.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InputsMismatch {
    /// Another kept repertoire.
    #[error("the adaptation system belongs to repertoire {system}, not {given}")]
    Repertoire {
        /// The system's.
        system: RepertoireId,
        /// The one given.
        given: RepertoireId,
    },
    /// Another basis.
    #[error("the adaptation system was made with another basis")]
    Basis,
    /// Other prior samples.
    #[error(
        "the adaptation system was clustered over other prior samples (cluster it again over this offline directory's)"
    )]
    Priors,
}

impl AdaptationSystem {
    /// Whether this system belongs to `inputs`: the one check the archive
    /// (continuing from a system, republishing a saved one) and the
    /// learners (taking one) make.
    pub fn check_inputs(&self, inputs: &SystemInputs) -> Result<(), InputsMismatch> {
        if self.kept_repertoire != inputs.kept_repertoire {
            return Err(InputsMismatch::Repertoire {
                system: self.kept_repertoire,
                given: inputs.kept_repertoire,
            });
        }
        if self.basis != inputs.basis {
            return Err(InputsMismatch::Basis);
        }
        if self.priors != inputs.priors {
            return Err(InputsMismatch::Priors);
        }
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_system_belongs_only_to_the_inputs_it_was_made_from() {
        let inputs = SystemInputs {
            kept_repertoire: RepertoireId(7),
            basis: 11,
            priors: 13,
        };
        let system = AdaptationSystem {
            version: 1,
            representation: Representation::Displacement,
            alpha: 1.0,
            kept_repertoire: inputs.kept_repertoire,
            basis: inputs.basis,
            priors: inputs.priors,
            large_threshold: 30,
            clusters: Vec::new(),
            assignment: Vec::new(),
            log_posterior: 0.0,
            sweeps: 0,
            seed: 1,
        };
        assert_eq!(system.check_inputs(&inputs), Ok(()));
        let other = |f: fn(&mut SystemInputs)| {
            let mut i = inputs;
            f(&mut i);
            system.check_inputs(&i).unwrap_err()
        };
        assert!(matches!(
            other(|i| i.kept_repertoire = RepertoireId(8)),
            InputsMismatch::Repertoire { .. }
        ));
        assert_eq!(other(|i| i.basis = 12), InputsMismatch::Basis);
        assert_eq!(other(|i| i.priors = 14), InputsMismatch::Priors);
    }
}
