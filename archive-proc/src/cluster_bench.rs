//! `archive-proc bench-cluster`: the archive's clustering at a fleet's
//! scale (issue 29), on synthetic archives of many environments.
//!
//! The archives are [`crate::synthetic`]'s ([`Generator`]).
//!
//! Per archive size E it measures: the likelihood table over E episodes;
//! one full sweep from the generating configuration (the converged state a
//! running archive holds); then a fleet's update, 100 new episodes: their
//! table rows, [`dpmm::gibbs::UPDATE_SWEEPS`] incremental sweeps, the
//! refits and the system's encoding (publish); the same sweeps cold, from
//! no kept statistics (a restarted archive's first update; the result must
//! be the same); the same refits cold, every changed cluster fitted from
//! its best sample with restarts instead of from the previous system's
//! kernel (`Refit::warm`), and the warm fits' objective against the cold
//! ones' (log likelihood per interaction of the fit sample: the median and
//! the lowest over the warm-started outputs; positive is better); peak
//! resident memory over the size's whole run (table,
//! full sweep and update); the ARI against the generating environments,
//! over the archive and over the new episodes alone (the old ones start
//! where they belong). Where it can finish
//! (`--exact-up-to`), the same update as the archive ran it before issue
//! 29: the whole table recomputed, full sweeps whose large clusters re-sum
//! their Eq. 47 terms over their members at every change
//! (`Clustering::resumming_on_every_change`), every large cluster refitted
//! whole.

use std::time::Instant;

use anyhow::Result;
use dpmm::gibbs::{Clustering, GibbsConfig, Visits};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::system::Refit;
use dynamics::{AdaptationSystem, ClusterModel, EpisodeId, GpParams, RepertoireId};

use crate::cluster::{effective_visits, kept_kernels};
pub use crate::synthetic::Generator;

/// Peak resident memory of this process since the last reset, MiB (Linux
/// `VmHWM`).
fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))?
                .split_whitespace()
                .nth(1)?
                .parse::<f64>()
                .ok()
        })
        .map_or(f64::NAN, |k| k / 1024.0)
}

/// Resets the peak (Linux: writing 5 to `clear_refs`); false if it cannot.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// What the benchmark runs.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Archive sizes.
    pub sizes: Vec<usize>,
    /// New episodes of the update.
    pub new_episodes: usize,
    /// Sweeps of the update.
    pub update_sweeps: usize,
    /// Sizes up to this also run the exact update.
    pub exact_up_to: usize,
    /// Split-merge proposals per incremental sweep.
    pub split_merge: usize,
    /// Threads.
    pub threads: usize,
    /// Seed of the archives and the sampler.
    pub seed: u64,
}

/// One update's times and result.
#[derive(Clone, Debug)]
struct UpdateTimes {
    rows: f64,
    sweeps: f64,
    refits: f64,
    publish: f64,
    ari: f64,
    clusters: usize,
}

impl UpdateTimes {
    fn total(&self) -> f64 {
        self.rows + self.sweeps + self.refits + self.publish
    }
}

fn system_of(
    assignment: &[usize],
    models: Vec<ClusterModel>,
    log_posterior: f64,
    sweeps: u32,
    seed: u64,
) -> AdaptationSystem {
    AdaptationSystem {
        version: 1,
        representation: dynamics::Representation::Displacement,
        alpha: dpmm::gibbs::ALPHA,
        kept_repertoire: RepertoireId(0),
        basis: 0,
        priors: 0,
        large_threshold: dpmm::gibbs::LARGE_THRESHOLD as u32,
        clusters: models,
        assignment: assignment
            .iter()
            .enumerate()
            .map(|(i, &c)| (EpisodeId::new(0, 0, i as u64), c as u32))
            .collect(),
        log_posterior,
        sweeps,
        seed,
    }
}

/// Runs the benchmark, printing a table and the last line.
pub fn run(generator: &Generator, config: &BenchConfig) -> Result<()> {
    println!("archives: {}", generator.description);
    println!(
        "update: {} new episodes, {} incremental sweeps ({:?}); the update before issue 29 (whole table, full sweeps re-summing at every change, whole refits) up to {} episodes; {} threads",
        config.new_episodes,
        config.update_sweeps,
        Visits::incremental_with_split_merge(config.split_merge),
        config.exact_up_to,
        config.threads
    );
    if !reset_peak_rss() {
        println!("(peak memory cannot be reset here: each row's peak is the run's so far)");
    }
    println!(
        "\nepisodes | table (s) | full sweep (s) | update: rows (s) | sweeps (s) | refits (s) | publish (s) | total (s) | sweeps cold (s) | refits cold (s) | warm - cold fit, median / lowest | update before (s) | peak (MiB) | clusters | ARI update | ARI new episodes | ARI before"
    );
    let mut last = None;
    for &e in &config.sizes {
        reset_peak_rss();
        let line = one_size(generator, config, e)?;
        last = Some(line);
    }
    if let Some((e, update, sweep, peak, ari)) = last {
        println!(
            "bench-cluster: {e} episodes, update {update:.2} s, sweep {sweep:.2} s, peak {peak:.0} MiB, ARI {ari:.3}"
        );
    }
    Ok(())
}

/// One archive size's row; returns (E, update s, sweep s, peak MiB, ARI).
fn one_size(
    generator: &Generator,
    config: &BenchConfig,
    e: usize,
) -> Result<(usize, f64, f64, f64, f64)> {
    let total = e + config.new_episodes;
    let (data, truth) = generator.draw(total, config.seed)?;
    let samples = &generator.samples;
    let threads = config.threads;
    let gibbs = GibbsConfig {
        seed: config.seed,
        ..GibbsConfig::default()
    };
    let mle = gp::MleConfig {
        seed: config.seed,
        ..gp::MleConfig::default()
    };
    // The archive before the update: its table and one full sweep from the
    // generating configuration.
    let old = &data[..e];
    let started = Instant::now();
    let mut table = LikelihoodTable::compute(old, samples, threads)?;
    let table_s = started.elapsed().as_secs_f64();
    let start: Vec<Option<usize>> = truth[..e].iter().map(|&t| Some(t)).collect();
    let started = Instant::now();
    let mut sampler = Clustering::new(&table, old, samples, gibbs)?.with_threads(threads);
    let before = sampler.run_from(&start, 1)?;
    let sweep_s = started.elapsed().as_secs_f64();
    let stats = sampler.into_stats();
    // The system that archive published (its refits, not timed).
    let refit = Refit {
        threads,
        ..Refit::new(&mle, 1.0)
    };
    let models = dpmm::system::cluster_models(
        &before.assignment,
        &table,
        old,
        samples,
        gibbs.large_threshold,
        &refit,
    )?;
    let previous = system_of(
        &before.assignment,
        models,
        before.log_posterior,
        1,
        config.seed,
    );

    // The update.
    let fresh = &data[e..];
    let started = Instant::now();
    table.extend(LikelihoodTable::compute(fresh, samples, threads)?)?;
    let rows_s = started.elapsed().as_secs_f64();
    let start: Vec<Option<usize>> = before
        .assignment
        .iter()
        .map(|&c| Some(c))
        .chain(std::iter::repeat_n(None, fresh.len()))
        .collect();
    let started = Instant::now();
    let mut sampler = Clustering::new(&table, &data, samples, gibbs)?
        .with_threads(threads)
        .with_stats(stats)?;
    let visits = effective_visits(
        Visits::incremental_with_split_merge(config.split_merge),
        &start,
    );
    let run = sampler.run_with(&start, config.update_sweeps, visits)?;
    let sweeps_s = started.elapsed().as_secs_f64();
    drop(sampler);
    // The same sweeps cold: a restarted archive has no statistics yet.
    let started = Instant::now();
    let cold = Clustering::new(&table, &data, samples, gibbs)?
        .with_threads(threads)
        .run_with(&start, config.update_sweeps, visits)?;
    let cold_sweeps_s = started.elapsed().as_secs_f64();
    anyhow::ensure!(
        cold == run,
        "the same sweeps without the kept statistics gave another result"
    );
    let started = Instant::now();
    // The previous system's clusters were all refitted whole.
    let kernels = kept_kernels(
        &run.assignment,
        &start,
        &previous,
        &vec![0; previous.clusters.len()],
    );
    let refit = Refit {
        kept: kernels.kept,
        warm: kernels.warm,
        threads,
        ..Refit::new(&mle, 1.0)
    };
    let models = dpmm::system::cluster_models(
        &run.assignment,
        &table,
        &data,
        samples,
        gibbs.large_threshold,
        &refit,
    )?;
    let refits_s = started.elapsed().as_secs_f64();
    // The same refits with no warm start (every changed cluster from its
    // best sample with restarts, as before), and how the warm fits'
    // objective compares.
    let cold_refit = Refit {
        warm: Vec::new(),
        ..refit.clone()
    };
    let started = Instant::now();
    let cold_models = dpmm::system::cluster_models(
        &run.assignment,
        &table,
        &data,
        samples,
        gibbs.large_threshold,
        &cold_refit,
    )?;
    let cold_refits_s = started.elapsed().as_secs_f64();
    let warm_gain = warm_objective_gain(&run.assignment, &data, &refit, &models, &cold_models)?;
    let started = Instant::now();
    let system = system_of(&run.assignment, models, run.log_posterior, 21, config.seed);
    let bytes = dynamics::artifact::encode(&system, std::path::Path::new("bench.sys"))?;
    let publish_s = started.elapsed().as_secs_f64();
    let update = UpdateTimes {
        rows: rows_s,
        sweeps: sweeps_s,
        refits: refits_s,
        publish: publish_s,
        ari: dpmm::metrics::adjusted_rand_index(&truth, &run.assignment),
        clusters: run.clusters(),
    };
    // The new episodes alone: an ARI over the whole archive, whose old
    // episodes start where they belong, would hide their placement.
    let ari_new = dpmm::metrics::adjusted_rand_index(&truth[e..], &run.assignment[e..]);
    drop(bytes);
    let peak = peak_rss_mib();

    let exact = if e <= config.exact_up_to {
        Some(exact_update(
            &data,
            &truth,
            &before.assignment,
            samples,
            gibbs,
            &mle,
            config,
        )?)
    } else {
        None
    };
    println!(
        "{e} | {table_s:.2} | {sweep_s:.2} | {:.3} | {:.2} | {:.2} | {:.3} | {:.2} | {cold_sweeps_s:.2} | {cold_refits_s:.2} | {} | {} | {peak:.0} | {} | {:.3} | {ari_new:.3} | {}",
        update.rows,
        update.sweeps,
        update.refits,
        update.publish,
        update.total(),
        warm_gain.map_or("-".to_string(), |(m, lo)| format!("{m:+.4} / {lo:+.4}")),
        exact
            .as_ref()
            .map_or("-".to_string(), |x| format!("{:.2}", x.total())),
        update.clusters,
        update.ari,
        exact
            .as_ref()
            .map_or("-".to_string(), |x| format!("{:.3}", x.ari)),
    );
    Ok((e, update.total(), sweep_s, peak, update.ari))
}

/// Per output of each warm-started cluster, (the warm refit's objective -
/// the cold one's) per interaction of its fit sample
/// ([`dpmm::system::refit_objective`]): the median and the lowest, or
/// `None` if no cluster started warm.
fn warm_objective_gain(
    assignment: &[usize],
    data: &[EpisodeData],
    refit: &Refit,
    warm: &[ClusterModel],
    cold: &[ClusterModel],
) -> Result<Option<(f64, f64)>> {
    let mut gains = Vec::new();
    for (j, (w, c)) in warm.iter().zip(cold).enumerate() {
        if refit.warm_start(j, w.episodes as usize).is_none() || !w.refitted {
            continue;
        }
        for d in 0..w.params.len() {
            let members: Vec<gp::Dataset> = assignment
                .iter()
                .zip(data)
                .filter(|(a, _)| **a == j)
                .map(|(_, e)| e.datasets[d].clone())
                .collect();
            let (ow, points) = dpmm::system::refit_objective(j, &w.params[d], &members, refit)?;
            let (oc, _) = dpmm::system::refit_objective(j, &c.params[d], &members, refit)?;
            gains.push((ow - oc) / points as f64);
        }
    }
    if gains.is_empty() {
        return Ok(None);
    }
    gains.sort_by(f64::total_cmp);
    Ok(Some((gains[gains.len() / 2], gains[0])))
}

/// The update as the archive ran it before issue 29 (module docs).
fn exact_update(
    data: &[EpisodeData],
    truth: &[usize],
    before: &[usize],
    samples: &[Vec<GpParams>],
    gibbs: GibbsConfig,
    mle: &gp::MleConfig,
    config: &BenchConfig,
) -> Result<UpdateTimes> {
    let started = Instant::now();
    let table = LikelihoodTable::compute(data, samples, config.threads)?;
    let rows = started.elapsed().as_secs_f64();
    let start: Vec<Option<usize>> = before
        .iter()
        .map(|&c| Some(c))
        .chain(std::iter::repeat_n(None, data.len() - before.len()))
        .collect();
    let started = Instant::now();
    let run = Clustering::new(&table, data, samples, gibbs)?
        .with_threads(config.threads)
        .resumming_on_every_change()
        .run_from(&start, config.update_sweeps)?;
    let sweeps = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let refit = Refit {
        max_episodes: usize::MAX,
        threads: config.threads,
        ..Refit::new(mle, 1.0)
    };
    let models = dpmm::system::cluster_models(
        &run.assignment,
        &table,
        data,
        samples,
        gibbs.large_threshold,
        &refit,
    )?;
    let refits = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let system = system_of(&run.assignment, models, run.log_posterior, 21, config.seed);
    dynamics::artifact::encode(&system, std::path::Path::new("bench.sys"))?;
    Ok(UpdateTimes {
        rows,
        sweeps,
        refits,
        publish: started.elapsed().as_secs_f64(),
        ari: dpmm::metrics::adjusted_rand_index(truth, &run.assignment),
        clusters: run.clusters(),
    })
}
