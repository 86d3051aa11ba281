//! `archive-proc cluster`: the archive's episodes clustered by dynamics
//! (Sec. IV-D) into an adaptation system, with the report that judges it.
//!
//! Reads the episodes through [`Archive::episodes`], the offline artifacts
//! (kept repertoire, basis, prior samples) from their directory, and runs
//! the `dpmm` sampler. An episode that cannot be used (another repertoire,
//! an unknown gait, a non-finite value) is skipped with a logged reason.
//! Labels (the true environments of generated data) are read only for the
//! report, after the clustering.

use std::path::{Path, PathBuf};

use dpmm::gibbs::{GibbsConfig, GibbsRun, Visits};
use dpmm::likelihood::EpisodeData;
use dpmm::observation::Observed;
use dynamics::{
    AdaptationSystem, Baseline, DistortionBasis, Episode, EpisodeId, OfflinePaths, PriorSamples,
    Repertoire, RepertoireId, Representation, artifact, content_id,
};

use crate::Archive;
pub use crate::cluster_view::{
    ClusterView, KeptKernels, Refreshed, effective_visits, kept_kernels,
};

/// The offline artifacts a clustering needs, checked to belong together.
#[derive(Clone, Debug)]
pub struct OfflineInputs {
    /// The kept repertoire (the episodes' gait indices).
    pub kept: Repertoire,
    /// Its baselines.
    pub baselines: Vec<Baseline>,
    /// The distortion basis.
    pub basis: DistortionBasis,
    /// The prior samples.
    pub priors: PriorSamples,
}

impl OfflineInputs {
    /// What a system made from these inputs belongs to.
    pub fn system_inputs(&self) -> dynamics::SystemInputs {
        dynamics::SystemInputs {
            kept_repertoire: RepertoireId::of(&self.kept),
            basis: content_id(&self.basis),
            priors: content_id(&self.priors),
        }
    }

    /// Loads them from an offline directory.
    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        let p = OfflinePaths::in_dir(dir);
        let kept = Repertoire::load(&p.kept)?;
        let basis: DistortionBasis = artifact::load(&p.basis)?;
        let priors: PriorSamples = artifact::load(&p.priors)?;
        let kept_id = RepertoireId::of(&kept);
        anyhow::ensure!(
            basis.kept_repertoire == kept_id,
            "{}: the basis belongs to kept repertoire {}, not {} ({kept_id}); run `colearn offline` again",
            dir.display(),
            basis.kept_repertoire,
            p.kept.display()
        );
        anyhow::ensure!(
            priors.basis == content_id(&basis),
            "{}: the prior samples were fitted on another basis; run `colearn offline` again",
            dir.display()
        );
        anyhow::ensure!(
            !priors.samples.is_empty(),
            "{}: no prior samples",
            p.priors.display()
        );
        let baselines = kept.baselines()?;
        Ok(Self {
            kept,
            baselines,
            basis,
            priors,
        })
    }

    /// Each prior sample's parameters per output of `representation`.
    pub fn sample_params(&self, representation: Representation) -> Vec<Vec<dynamics::GpParams>> {
        self.priors
            .samples
            .iter()
            .map(|s| s.params(representation).to_vec())
            .collect()
    }
}

/// How to cluster.
#[derive(Clone, Debug)]
pub struct ClusterOptions {
    /// The representation of the GPs.
    pub representation: Representation,
    /// The sampler.
    pub gibbs: GibbsConfig,
    /// Threads for the likelihood table.
    pub threads: usize,
    /// Write the likelihood table here as CSV.
    pub export_likelihoods: Option<PathBuf>,
    /// Reuse the likelihood rows persisted in this file and add the ones
    /// computed ([`crate::likelihood_rows`]): the one-off [`cluster`] reads
    /// it; a [`ClusterView`] is given its file when made. A seed archive
    /// clustered with the rows file of the systems directory an archive
    /// will serve from spares that archive's first update the whole table.
    pub likelihood_rows: Option<PathBuf>,
    /// Start from this system's configuration (incremental clustering).
    pub from: Option<AdaptationSystem>,
    /// Set to stop the sweeps early (the best of those done is kept).
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Which episodes the sweeps of a clustering `from` a system visit
    /// ([`effective_visits`]: small archives are swept whole regardless).
    pub visits: Visits,
}

impl ClusterOptions {
    /// A clustering from scratch by the paper's sampler (Sec. V-D: alpha 1,
    /// 200 sweeps) seeded with `seed`, on `threads` threads.
    pub fn fresh(representation: Representation, seed: u64, threads: usize) -> Self {
        Self {
            representation,
            gibbs: GibbsConfig {
                seed,
                ..GibbsConfig::default()
            },
            threads,
            export_likelihoods: None,
            likelihood_rows: None,
            from: None,
            cancel: None,
            visits: Visits::All,
        }
    }
}

/// An episode the clustering used, or why it did not.
#[derive(Clone, Debug)]
pub struct Skipped {
    /// The episode.
    pub id: EpisodeId,
    /// Why.
    pub reason: String,
}

/// What a clustering produced.
#[derive(Clone, Debug)]
pub struct ClusterOutcome {
    /// The adaptation system.
    pub system: AdaptationSystem,
    /// The clustered episodes' ids, in archive order.
    pub episodes: Vec<EpisodeId>,
    /// The sampler's run (assignment over `episodes`).
    pub run: GibbsRun,
    /// Episodes left out.
    pub skipped: Vec<Skipped>,
    /// Seconds computing the likelihood table.
    pub table_seconds: f64,
    /// Seconds of the sweeps.
    pub sweep_seconds: f64,
    /// Seconds refitting the large clusters (Eq. 46-47 and MLE).
    pub refit_seconds: f64,
}

/// The episodes of `all` the clustering can use, and the others with why.
pub fn usable(all: Vec<Episode>, kept: RepertoireId, gaits: usize) -> (Vec<Episode>, Vec<Skipped>) {
    let mut ok = Vec::new();
    let mut skipped = Vec::new();
    for e in all {
        let reason = if e.repertoire != kept {
            Some(format!(
                "repertoire {} is not the kept repertoire {kept}",
                e.repertoire
            ))
        } else {
            e.validate(gaits).err().map(|err| err.to_string())
        };
        match reason {
            Some(reason) => {
                tracing::warn!(id = %e.id, %reason, "episode skipped by the clustering");
                skipped.push(Skipped { id: e.id, reason });
            }
            None => ok.push(e),
        }
    }
    (ok, skipped)
}

/// The clustering's view of `episodes`: their data sets per output of
/// `representation` over the offline inputs.
pub fn episode_data(
    episodes: &[Episode],
    inputs: &OfflineInputs,
    representation: Representation,
) -> anyhow::Result<Vec<EpisodeData>> {
    Ok(episodes
        .iter()
        .map(|e| {
            let observed: Vec<Observed> = e.interactions.iter().map(Observed::from).collect();
            EpisodeData::new(
                &inputs.basis,
                &inputs.baselines,
                &observed,
                representation,
                &inputs.priors.noise_epsilons,
            )
        })
        .collect::<Result<Vec<_>, _>>()?)
}

/// Clusters the archive's episodes (all of them read, every likelihood row
/// computed: the one-off command; a serving archive keeps a
/// [`ClusterView`] instead).
pub fn cluster(
    archive: &Archive,
    inputs: &OfflineInputs,
    options: &ClusterOptions,
) -> anyhow::Result<ClusterOutcome> {
    let mut view = ClusterView::new(
        inputs,
        options.representation,
        options.likelihood_rows.as_deref(),
    )?;
    let refreshed = view.refresh(archive, inputs, options.threads)?;
    let mut outcome = view.cluster(inputs, options)?;
    outcome.table_seconds = refreshed.seconds;
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{ArcParams, EpisodeInteraction};

    fn episode(id: u64, repertoire: u64, gait: u32, dx: f64) -> Episode {
        Episode {
            id: EpisodeId::new(1, 0, id),
            robot: 1,
            repertoire: RepertoireId(repertoire),
            recorded_at_ms: 1,
            interactions: vec![EpisodeInteraction {
                gait,
                displacement: [dx, 0.0],
                yaw_change: 0.0,
                arc: ArcParams::new(0.1, 0.01, 0.0),
                collided: false,
            }],
        }
    }

    #[test]
    fn foreign_unknown_and_non_finite_episodes_are_skipped_with_a_reason() {
        let all = vec![
            episode(1, 7, 3, 0.5),
            episode(2, 8, 3, 0.5),
            episode(3, 7, 99, 0.5),
            episode(4, 7, 3, f64::NAN),
        ];
        let (ok, skipped) = usable(all, RepertoireId(7), 10);
        assert_eq!(ok.len(), 1);
        assert_eq!(ok[0].id, EpisodeId::new(1, 0, 1));
        let reasons: Vec<&str> = skipped.iter().map(|s| s.reason.as_str()).collect();
        assert_eq!(skipped.len(), 3, "{reasons:?}");
        assert!(reasons[0].contains("repertoire"), "{reasons:?}");
        assert!(reasons[1].contains("99"), "{reasons:?}");
        assert!(
            reasons[2].contains("NaN") || reasons[2].contains("dx"),
            "{reasons:?}"
        );
    }
}
