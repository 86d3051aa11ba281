//! `archive-proc bench-cluster`: the archive's clustering at a fleet's
//! scale (issue 29), on synthetic archives of many environments.
//!
//! How an archive is made ([`Generator`]): each environment is one GP per
//! output (mean X_d w, Matern 3/2 kernel, noise sigma_n^2 D per gait), and
//! an episode is 6-20 gaits drawn uniformly, its distortions one draw of
//! that GP at the gaits' coordinates. With `--offline DIR` the environments
//! are the simulator's: every other prior sample of `colearn offline` (each
//! the model fitted to one simulated environment's interactions) generates
//! episodes on the real basis coordinates and noise scales of the kept
//! repertoire, and the remaining samples are the clustering's prior, so no
//! episode's environment is a prior sample (as Table I's are not). Without
//! it, environments have random weights on 5-D coordinates of 400 gaits and
//! 128 prior samples lie near them.
//!
//! Per archive size E it measures: the likelihood table over E episodes;
//! one full sweep from the generating configuration (the converged state a
//! running archive holds); then a fleet's update, 100 new episodes: their
//! table rows, [`dpmm::gibbs::UPDATE_SWEEPS`] incremental sweeps, the
//! refits and the system's encoding (publish); the same sweeps cold, from
//! no kept statistics (a restarted archive's first update; the result must
//! be the same); peak resident memory over the size's whole run (table,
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
use gp::{Dataset, Points};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::cluster::{OfflineInputs, effective_visits, kept_kernels};

/// Gaits of the synthetic repertoire.
const SYNTHETIC_GAITS: usize = 400;
/// Coordinates of the synthetic basis.
const SYNTHETIC_DIMS: usize = 5;
/// Prior samples of the synthetic prior.
const SYNTHETIC_SAMPLES: usize = 128;
/// Outputs (the displacement representation: dx, dy).
const OUTPUTS: usize = 2;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

/// What generates a synthetic archive.
#[derive(Clone, Debug)]
pub struct Generator {
    /// Per output, every gait's coordinates.
    coordinates: Vec<Points>,
    /// Per output, every gait's noise scale D.
    scales: Vec<Vec<f64>>,
    /// Each environment's GP per output.
    environments: Vec<Vec<GpParams>>,
    /// The clustering's prior samples.
    pub samples: Vec<Vec<GpParams>>,
    /// What the archive is made of, for the report.
    pub description: String,
}

impl Generator {
    /// Random environments on a random basis.
    pub fn synthetic(environments: usize, seed: u64) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let rows: Vec<Vec<f64>> = (0..SYNTHETIC_GAITS)
            .map(|_| (0..SYNTHETIC_DIMS).map(|_| normal(&mut rng)).collect())
            .collect();
        let points = Points::from_rows(&rows)?;
        let params = |w: Vec<f64>, noise: f64| GpParams {
            weights: w,
            length_scales: vec![1.5; SYNTHETIC_DIMS],
            signal_variance: 0.02,
            noise_variance: noise,
        };
        let weights: Vec<Vec<Vec<f64>>> = (0..environments)
            .map(|_| {
                (0..OUTPUTS)
                    .map(|_| {
                        (0..SYNTHETIC_DIMS)
                            .map(|_| 0.3 * normal(&mut rng))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let envs = weights
            .iter()
            .map(|e| e.iter().map(|w| params(w.clone(), 0.01)).collect())
            .collect();
        let samples = (0..SYNTHETIC_SAMPLES)
            .map(|l| {
                let e = &weights[l % environments];
                e.iter()
                    .map(|w| {
                        let near = w.iter().map(|v| v + 0.05 * normal(&mut rng)).collect();
                        params(near, 0.01 + 0.005 * rng.random::<f64>())
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            coordinates: vec![points.clone(), points],
            scales: vec![vec![1.0; SYNTHETIC_GAITS]; OUTPUTS],
            environments: envs,
            samples,
            description: format!(
                "synthetic: {environments} environments, random weights on {SYNTHETIC_DIMS}-D coordinates of {SYNTHETIC_GAITS} gaits, {SYNTHETIC_SAMPLES} prior samples near them"
            ),
        })
    }

    /// The simulator's environments: every other prior sample of `inputs`
    /// generates (up to `environments` of them), the others are the prior.
    pub fn offline(inputs: &OfflineInputs, environments: usize) -> Result<Self> {
        let repr = dynamics::Representation::Displacement;
        let all = inputs.sample_params(repr);
        anyhow::ensure!(
            all.len() >= 4,
            "{} prior samples: at least 4 are needed (half generate, half are the prior)",
            all.len()
        );
        let generating: Vec<Vec<GpParams>> =
            all.iter().step_by(2).take(environments).cloned().collect();
        let samples: Vec<Vec<GpParams>> = all.iter().skip(1).step_by(2).cloned().collect();
        let gaits: Vec<usize> = (0..inputs.kept.len()).collect();
        let scales =
            dpmm::observation::NoiseScales::new(&inputs.baselines, &inputs.priors.noise_epsilons);
        let mut coordinates = Vec::new();
        let mut per_gait = Vec::new();
        for output in dpmm::outputs_of(repr) {
            coordinates.push(dpmm::observation::inputs(&inputs.basis, output, &gaits)?);
            per_gait.push(
                gaits
                    .iter()
                    .map(|&g| {
                        let o = dpmm::Observed {
                            gait: g,
                            displacement: [0.0; 2],
                            arc: dynamics::ArcParams::new(0.0, 0.0, 0.0),
                        };
                        scales.of(output, &o)
                    })
                    .collect(),
            );
        }
        Ok(Self {
            description: format!(
                "the simulator's: {} environments (prior samples 0, 2, 4, ... of the offline directory), episodes on its {} kept gaits, the other {} samples as the prior",
                generating.len(),
                gaits.len(),
                samples.len()
            ),
            coordinates,
            scales: per_gait,
            environments: generating,
            samples,
        })
    }

    /// Environments.
    pub fn environments(&self) -> usize {
        self.environments.len()
    }

    /// `episodes` episodes, episode i from environment i mod E, and their
    /// environments.
    pub fn draw(&self, episodes: usize, seed: u64) -> Result<(Vec<EpisodeData>, Vec<usize>)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let gaits = self.coordinates[0].len();
        let mut data = Vec::with_capacity(episodes);
        let mut truth = Vec::with_capacity(episodes);
        for i in 0..episodes {
            let env = i % self.environments.len();
            let n = rng.random_range(6..=20);
            let picked: Vec<usize> = (0..n).map(|_| rng.random_range(0..gaits)).collect();
            let datasets = (0..OUTPUTS)
                .map(|d| self.draw_output(&picked, d, &self.environments[env][d], &mut rng))
                .collect::<Result<Vec<_>>>()?;
            data.push(EpisodeData {
                interactions: n,
                datasets,
            });
            truth.push(env);
        }
        Ok((data, truth))
    }

    /// One draw of output `d`'s GP at `gaits`.
    fn draw_output(
        &self,
        gaits: &[usize],
        d: usize,
        params: &GpParams,
        rng: &mut ChaCha8Rng,
    ) -> Result<Dataset> {
        let model = dpmm::observation::model(params)?;
        let coords = &self.coordinates[d];
        let n = gaits.len();
        let scale: Vec<f64> = gaits.iter().map(|&g| self.scales[d][g]).collect();
        let cov = DMatrix::from_fn(n, n, |a, b| {
            let k = model
                .kernel
                .eval(coords.row(gaits[a]), coords.row(gaits[b]));
            if a == b {
                k + model.noise.variance_at(scale[a]) + 1e-10 * params.signal_variance
            } else {
                k
            }
        });
        let l = cov
            .cholesky()
            .ok_or_else(|| anyhow::anyhow!("an environment's covariance is not positive"))?
            .unpack();
        let z = DVector::from_fn(n, |_, _| normal(rng));
        let noise = l * z;
        let rows: Vec<&[f64]> = gaits.iter().map(|&g| coords.row(g)).collect();
        let y = (0..n)
            .map(|a| {
                rows[a]
                    .iter()
                    .zip(&params.weights)
                    .map(|(x, w)| x * w)
                    .sum::<f64>()
                    + noise[a]
            })
            .collect();
        Ok(Dataset::new(Points::from_rows(&rows)?, y)?.with_noise_scale(scale)?)
    }
}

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
        "\nepisodes | table (s) | full sweep (s) | update: rows (s) | sweeps (s) | refits (s) | publish (s) | total (s) | sweeps cold (s) | update before (s) | peak (MiB) | clusters | ARI update | ARI new episodes | ARI before"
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
    let refit = Refit {
        // The previous system's clusters were all refitted whole.
        kept: kept_kernels(
            &run.assignment,
            &start,
            &previous,
            &vec![0; previous.clusters.len()],
        )
        .kept,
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
        "{e} | {table_s:.2} | {sweep_s:.2} | {:.3} | {:.2} | {:.2} | {:.3} | {:.2} | {cold_sweeps_s:.2} | {} | {peak:.0} | {} | {:.3} | {ari_new:.3} | {}",
        update.rows,
        update.sweeps,
        update.refits,
        update.publish,
        update.total(),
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
