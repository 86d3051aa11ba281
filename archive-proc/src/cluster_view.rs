//! The archive as its clustering sees it, kept between clusterings
//! (issue 29): [`ClusterView`] reads only what was stored since it last
//! did and reuses persisted likelihood rows; the rules of a fleet's update
//! ([`effective_visits`], [`kept_kernels`]) live beside it.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use dpmm::gibbs::{Clustering, Visits};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::system::Refit;
use dynamics::{AdaptationSystem, Episode, EpisodeId, RepertoireId, Representation, content_id};

use crate::Archive;
use crate::cluster::{
    ClusterOptions, ClusterOutcome, OfflineInputs, Skipped, episode_data, usable,
};
use crate::likelihood_rows::LikelihoodRows;

/// The archive as its clustering sees it, kept between clusterings: the
/// usable episodes in upload order, their data sets and likelihood rows.
/// [`Self::refresh`] reads only the episodes stored since it last did, and
/// takes their rows from the persisted ones ([`LikelihoodRows`]) where it
/// can, so an update costs what is new, not the archive's size.
#[derive(Debug)]
pub struct ClusterView {
    representation: Representation,
    inputs: dynamics::SystemInputs,
    samples: Vec<Vec<dynamics::GpParams>>,
    kept: RepertoireId,
    gaits: usize,
    episodes: Vec<Episode>,
    data: Vec<EpisodeData>,
    table: LikelihoodTable,
    skipped: Vec<Skipped>,
    after_seq: i64,
    rows: Option<LikelihoodRows>,
    /// The large clusters' statistics (`dpmm::stats`), kept for the next
    /// clustering: episodes are only appended, so they stay valid.
    stats: Option<dpmm::stats::StatsColumns>,
    /// The version of the last system this view made and its clusters'
    /// churn since their last whole refit ([`KeptKernels`]).
    churn: Option<(u64, Vec<usize>)>,
}

/// What a [`ClusterView::refresh`] read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refreshed {
    /// Usable episodes added.
    pub episodes: usize,
    /// Their rows computed.
    pub rows_computed: usize,
    /// Their rows read from the persisted ones.
    pub rows_reused: usize,
    /// Seconds reading, preparing and computing.
    pub seconds: f64,
}

impl ClusterView {
    /// An empty view of `representation` over `inputs`; `rows`, if given,
    /// is the file whose rows are reused and to which new ones are added.
    pub fn new(
        inputs: &OfflineInputs,
        representation: Representation,
        rows: Option<&Path>,
    ) -> anyhow::Result<Self> {
        let samples = inputs.sample_params(representation);
        let rows = rows
            .map(|p| {
                LikelihoodRows::open(p, representation, &inputs.system_inputs(), samples.len())
            })
            .transpose()?;
        Ok(Self {
            representation,
            inputs: inputs.system_inputs(),
            table: LikelihoodTable::empty(samples.len()),
            samples,
            kept: RepertoireId::of(&inputs.kept),
            gaits: inputs.kept.len(),
            episodes: Vec::new(),
            data: Vec::new(),
            skipped: Vec::new(),
            after_seq: 0,
            rows,
            stats: None,
            churn: None,
        })
    }

    /// Reads the episodes stored since the last refresh and prepares them
    /// over `inputs` (the view's: checked), their likelihood rows on
    /// `threads` threads.
    pub fn refresh(
        &mut self,
        archive: &Archive,
        inputs: &OfflineInputs,
        threads: usize,
    ) -> anyhow::Result<Refreshed> {
        anyhow::ensure!(
            self.inputs == inputs.system_inputs(),
            "a clustering view refreshed with other offline inputs"
        );
        let started = Instant::now();
        let (fresh, last) = archive.episodes_after(self.after_seq)?;
        let (fresh, mut skipped) = usable(fresh, self.kept, self.gaits);
        let prepared = episode_data(&fresh, inputs, self.representation)?;
        let digests: Vec<u64> = fresh.iter().map(crate::likelihood_rows::digest).collect();
        let mut rows: Vec<Option<Vec<f64>>> = fresh
            .iter()
            .zip(&digests)
            .map(|(e, &d)| {
                self.rows
                    .as_ref()
                    .and_then(|r| r.get(e.id, d))
                    .map(<[f64]>::to_vec)
            })
            .collect();
        let missing: Vec<usize> = (0..fresh.len()).filter(|&k| rows[k].is_none()).collect();
        let missing_data: Vec<EpisodeData> = missing.iter().map(|&k| prepared[k].clone()).collect();
        let finite = |r: Vec<f64>| r.iter().all(|v| v.is_finite()).then_some(r);
        let computed: Vec<Option<Vec<f64>>> =
            match LikelihoodTable::compute(&missing_data, &self.samples, threads) {
                Ok(t) => t.rows().map(|r| finite(r.to_vec())).collect(),
                // One episode whose likelihood fails is skipped, not the update.
                Err(_) => missing_data
                    .iter()
                    .map(|d| {
                        LikelihoodTable::compute(std::slice::from_ref(d), &self.samples, 1)
                            .ok()
                            .and_then(|t| finite(t.row(0).to_vec()))
                    })
                    .collect(),
            };
        if let Some(file) = self.rows.as_mut() {
            let appended = file.append(
                missing
                    .iter()
                    .zip(&computed)
                    .filter_map(|(&k, r)| r.as_deref().map(|r| (fresh[k].id, digests[k], r))),
            );
            if let Err(e) = appended {
                // Rows not kept cost their recomputation after a restart;
                // the clustering goes on without the file.
                tracing::warn!(error = %format!("{e:#}"), "the likelihood rows can no longer be kept");
                self.rows = None;
            }
        }
        let rows_computed = computed.iter().flatten().count();
        for (&k, row) in missing.iter().zip(computed) {
            rows[k] = row;
        }
        let mut kept_episodes = Vec::with_capacity(fresh.len());
        let mut kept_data = Vec::with_capacity(fresh.len());
        for ((e, d), r) in fresh.into_iter().zip(prepared).zip(&rows) {
            if r.is_some() {
                kept_episodes.push(e);
                kept_data.push(d);
            } else {
                let reason =
                    "its likelihood under the prior samples failed or is not finite".to_string();
                tracing::warn!(id = %e.id, %reason, "episode skipped by the clustering");
                skipped.push(Skipped { id: e.id, reason });
            }
        }
        let values: Vec<f64> = rows.into_iter().flatten().flatten().collect();
        let added = kept_episodes.len();
        self.table.extend(LikelihoodTable::from_values(
            added,
            self.samples.len(),
            values,
        )?)?;
        self.episodes.extend(kept_episodes);
        self.data.extend(kept_data);
        // Only now: a failed refresh reads the same episodes again.
        if let Some(file) = self.rows.as_mut() {
            file.forget(
                self.episodes[self.episodes.len() - added..]
                    .iter()
                    .map(|e| e.id),
            );
        }
        self.skipped.extend(skipped);
        self.after_seq = last;
        Ok(Refreshed {
            episodes: added,
            rows_computed,
            rows_reused: added.saturating_sub(rows_computed),
            seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// The usable episodes, in upload order.
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }

    /// Clusters the view's episodes into an adaptation system.
    pub fn cluster(
        &mut self,
        inputs: &OfflineInputs,
        options: &ClusterOptions,
    ) -> anyhow::Result<ClusterOutcome> {
        anyhow::ensure!(
            !self.episodes.is_empty(),
            "no usable episodes{}",
            if self.skipped.is_empty() {
                String::new()
            } else {
                format!(" ({} skipped)", self.skipped.len())
            }
        );
        anyhow::ensure!(
            self.representation == options.representation && self.inputs == inputs.system_inputs(),
            "a clustering view of other inputs"
        );
        let repr = options.representation;
        if let Some(path) = &options.export_likelihoods {
            let ids: Vec<EpisodeId> = self.episodes.iter().map(|e| e.id).collect();
            let file = std::fs::File::create(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            self.table.write_csv(&ids, std::io::BufWriter::new(file))?;
        }
        let mut sampler = Clustering::new(&self.table, &self.data, &self.samples, options.gibbs)?
            .with_threads(options.threads);
        if let Some(stats) = self.stats.take() {
            sampler = sampler.with_stats(stats)?;
        }
        if let Some(flag) = &options.cancel {
            sampler = sampler.with_cancel(flag);
        }
        let started = Instant::now();
        let (run, version, past_sweeps, kept) = match &options.from {
            None => (sampler.run()?, 1, 0, KeptKernels::default()),
            Some(previous) => {
                anyhow::ensure!(
                    previous.representation == repr,
                    "the starting system is of the {} representation, not {}",
                    previous.representation.short_name(),
                    repr.short_name()
                );
                previous
                    .check_inputs(&inputs.system_inputs())
                    .map_err(|e| anyhow::anyhow!("the starting system: {e}"))?;
                let was: HashMap<EpisodeId, u32> = previous.assignment.iter().copied().collect();
                let start: Vec<Option<usize>> = self
                    .episodes
                    .iter()
                    .map(|e| {
                        was.get(&e.id)
                            .and_then(|&c| (c != u32::MAX).then_some(c as usize))
                    })
                    .collect();
                let visits = effective_visits(options.visits, &start);
                let run = sampler.run_with(&start, options.gibbs.sweeps, visits)?;
                // The churn is known only for a system this view made.
                let churn_before = match &self.churn {
                    Some((v, c)) if *v == previous.version => c.as_slice(),
                    _ => &[],
                };
                let kept = kept_kernels(&run.assignment, &start, previous, churn_before);
                (run, previous.version + 1, previous.sweeps, kept)
            }
        };
        self.stats = Some(sampler.into_stats());
        let sweep_seconds = started.elapsed().as_secs_f64();
        let started = Instant::now();
        let mle = gp::MleConfig {
            seed: options.gibbs.seed,
            ..gp::MleConfig::default()
        };
        let churn = if kept.churn.is_empty() {
            vec![0; run.clusters()]
        } else {
            kept.churn
        };
        let refit = Refit {
            kept: kept.kept,
            warm: kept.warm,
            threads: options.threads,
            ..Refit::new(&mle, inputs.priors.noise_factor(repr))
        };
        let clusters = dpmm::system::cluster_models(
            &run.assignment,
            &self.table,
            &self.data,
            &self.samples,
            options.gibbs.large_threshold,
            &refit,
        )?;
        let refit_seconds = started.elapsed().as_secs_f64();
        self.churn = Some((version, churn));
        let system = AdaptationSystem {
            version,
            representation: repr,
            alpha: options.gibbs.alpha,
            kept_repertoire: self.kept,
            basis: content_id(&inputs.basis),
            priors: content_id(&inputs.priors),
            large_threshold: options.gibbs.large_threshold as u32,
            clusters,
            assignment: self
                .episodes
                .iter()
                .zip(&run.assignment)
                .map(|(e, &c)| (e.id, c as u32))
                .collect(),
            log_posterior: run.log_posterior,
            sweeps: past_sweeps + options.gibbs.sweeps as u32,
            seed: options.gibbs.seed,
        };
        Ok(ClusterOutcome {
            system,
            episodes: self.episodes.iter().map(|e| e.id).collect(),
            run,
            skipped: self.skipped.clone(),
            table_seconds: 0.0,
            sweep_seconds,
            refit_seconds,
        })
    }
}

/// `visits`, or every episode if an incremental sweep would visit at least
/// as many episodes as the archive holds (a small archive is swept whole, as
/// the paper's sampler does).
pub fn effective_visits(visits: Visits, start: &[Option<usize>]) -> Visits {
    match visits {
        Visits::Incremental {
            neighbours, random, ..
        } => {
            let fresh = start.iter().filter(|s| s.is_none()).count();
            if fresh * (1 + neighbours) + random >= start.len() {
                Visits::All
            } else {
                visits
            }
        }
        Visits::All => Visits::All,
    }
}

/// Which clusters keep the previous system's kernel, and how far each has
/// drifted since its last whole refit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KeptKernels {
    /// Per cluster of the new assignment, the previous system's parameters
    /// it keeps, if any.
    pub kept: Vec<Option<Vec<dynamics::GpParams>>>,
    /// Per cluster of the new assignment that does not keep a kernel, the
    /// parameters of the previous system's refitted cluster it continues:
    /// its refit's start where that refit is on a sample
    /// (`dpmm::system::Refit::warm`, which decides).
    pub warm: Vec<Option<Vec<dynamics::GpParams>>>,
    /// Per cluster, the episodes that joined or left it since its kernel
    /// was last refitted (0 for a cluster refitted now).
    pub churn: Vec<usize>,
}

/// Per cluster of `assignment`, the previous system's parameters if the
/// cluster continues one of its refitted clusters (the one holding most of
/// its episodes) and the episodes that joined or left it since that
/// cluster's kernel was last refitted, `churn_before[p]` plus this update's,
/// are at most [`dpmm::system::KEEP_KERNEL_FRACTION`] of it
/// (`dpmm::system::keeps_kernel`), and it is larger than a refit's sample
/// ([`dpmm::system::MLE_EPISODES`]: below it the refit is whole and cheap).
/// `start` holds each episode's previous cluster; `churn_before` the
/// previous clusters' churn, empty if unknown (then no kernel is kept, and
/// every continued cluster's refit may start warm from the previous one).
pub fn kept_kernels(
    assignment: &[usize],
    start: &[Option<usize>],
    previous: &AdaptationSystem,
    churn_before: &[usize],
) -> KeptKernels {
    let clusters = assignment.iter().copied().max().map_or(0, |m| m + 1);
    let mut size = vec![0usize; clusters];
    let mut shared: Vec<HashMap<usize, usize>> = vec![HashMap::new(); clusters];
    for (&c, s) in assignment.iter().zip(start) {
        size[c] += 1;
        if let Some(p) = s {
            *shared[c].entry(*p).or_default() += 1;
        }
    }
    let mut kernels = KeptKernels::default();
    for c in 0..clusters {
        // The previous refitted cluster this one continues.
        let continued = shared[c]
            .iter()
            .max_by_key(|&(p, n)| (*n, std::cmp::Reverse(*p)))
            .and_then(|(&p, &n)| Some((p, n, previous.clusters.get(p)?)))
            .filter(|(_, _, before)| before.refitted);
        let large = size[c] > dpmm::system::MLE_EPISODES;
        let keep = continued.filter(|_| large).and_then(|(p, n, before)| {
            let drift = *churn_before.get(p)?;
            let changed = (size[c] - n) + (before.episodes as usize).saturating_sub(n);
            let churn = drift + changed;
            dpmm::system::keeps_kernel(size[c], churn).then(|| (before.params.clone(), churn))
        });
        let (kept, warm, churn) = match keep {
            Some((params, churn)) => (Some(params), None, churn),
            None => (None, continued.map(|(_, _, b)| b.params.clone()), 0),
        };
        kernels.kept.push(kept);
        kernels.warm.push(warm);
        kernels.churn.push(churn);
    }
    kernels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_archive_is_swept_whole_and_a_large_one_incrementally() {
        let incremental = Visits::Incremental {
            neighbours: 8,
            random: 256,
            split_merge: 0,
        };
        // 10 new episodes visit 10 x 9 + 256 = 346 episodes per sweep.
        let start =
            |n: usize| -> Vec<Option<usize>> { (0..n).map(|i| (i >= 10).then_some(0)).collect() };
        assert_eq!(effective_visits(incremental, &start(346)), Visits::All);
        assert_eq!(effective_visits(incremental, &start(347)), incremental);
        assert_eq!(effective_visits(Visits::All, &start(5000)), Visits::All);
    }

    #[test]
    fn only_a_large_refitted_cluster_that_barely_changed_keeps_its_kernel() {
        let params = |v: f64| {
            vec![dynamics::GpParams {
                weights: vec![v],
                length_scales: vec![1.0],
                signal_variance: 1.0,
                noise_variance: 0.1,
            }]
        };
        let model = |episodes: u32, refitted: bool, v: f64| dynamics::ClusterModel {
            episodes,
            interactions: episodes * 10,
            refitted,
            prior_sample: 0,
            params: params(v),
        };
        let previous = AdaptationSystem {
            version: 1,
            representation: Representation::Displacement,
            alpha: 1.0,
            kept_repertoire: RepertoireId(1),
            basis: 2,
            priors: 3,
            large_threshold: 30,
            clusters: vec![
                model(1000, true, 1.0),
                model(1000, true, 2.0),
                model(3, false, 3.0),
            ],
            assignment: Vec::new(),
            log_posterior: 0.0,
            sweeps: 1,
            seed: 0,
        };
        // Cluster 0 continues previous 0 with 20 new episodes (2%); cluster
        // 1 took half of previous 1 and 600 new ones; cluster 2 is
        // previous 2 (small, never refitted).
        let mut start = Vec::new();
        let mut assignment = Vec::new();
        for _ in 0..1000 {
            start.push(Some(0));
            assignment.push(0);
        }
        for _ in 0..20 {
            start.push(None);
            assignment.push(0);
        }
        for k in 0..1000 {
            start.push(Some(1));
            assignment.push(if k < 500 { 1 } else { 0 });
        }
        for _ in 0..600 {
            start.push(None);
            assignment.push(1);
        }
        for _ in 0..3 {
            start.push(Some(2));
            assignment.push(2);
        }
        let fresh = [0, 0, 0];
        let kept = kept_kernels(&assignment, &start, &previous, &fresh).kept;
        // Cluster 0 gained 500 of cluster 1's too: changed by 520 of 1520.
        assert_eq!(kept, vec![None, None, None]);
        // Without the 500 it keeps its kernel.
        let moved: Vec<usize> = assignment
            .iter()
            .zip(&start)
            .map(|(&c, s)| if *s == Some(1) && c == 0 { 1 } else { c })
            .collect();
        // Changed too much to keep a kernel, both large clusters start
        // their refits warm from the one they continue; the small one
        // continues no refitted cluster.
        let k = kept_kernels(&assignment, &start, &previous, &fresh);
        assert_eq!(k.warm, vec![Some(params(1.0)), Some(params(2.0)), None]);
        let k = kept_kernels(&moved, &start, &previous, &fresh);
        assert_eq!(k.kept[0], Some(params(1.0)));
        assert_eq!(k.warm[0], None, "kept: no refit to start");
        assert_eq!(k.churn[0], 20);
        assert_eq!(k.kept[1], None, "1000 of 1600 were there before");
        assert_eq!(k.kept[2], None, "small: refitted whole");
        // Drift adds up: 40 since the last refit, then 20 more, is 60 of
        // 1020, over 5%.
        let k = kept_kernels(&moved, &start, &previous, &[40, 0, 0]);
        assert_eq!(k.kept[0], None);
        assert_eq!(k.churn[0], 0, "refitted now");
        // An unknown drift (a restarted archive): refitted, warm.
        let k = kept_kernels(&moved, &start, &previous, &[]);
        assert_eq!(k.kept[0], None);
        assert_eq!(k.warm[0], Some(params(1.0)));
    }
}
