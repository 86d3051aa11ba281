//! `archive-proc bench-cluster`: the sampler's cost against the archive's
//! size, on synthetic archives shaped like real ones.
//!
//! Episodes of 6-20 interactions from 8 environments; each environment
//! distorts a gait linearly in its 5 coordinates (Eq. 21) plus noise; 128
//! prior samples, each near one environment's weights. The displacement
//! representation (2 outputs). Reports the likelihood table's time, sweeps
//! per second (clusters grow large, so Eq. 46-47 are exercised), clusters
//! found and peak resident memory.

use std::time::Instant;

use anyhow::Result;
use dpmm::gibbs::{Clustering, GibbsConfig};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dynamics::GpParams;
use gp::{Dataset, Points};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DIMS: usize = 5;
const ENVIRONMENTS: usize = 8;
const SAMPLES: usize = 128;
const OUTPUTS: usize = 2;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller: enough for synthetic data.
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// A synthetic archive of `episodes` episodes and its prior samples.
pub fn synthetic(episodes: usize, seed: u64) -> Result<(Vec<EpisodeData>, Vec<Vec<GpParams>>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let weights: Vec<Vec<Vec<f64>>> = (0..ENVIRONMENTS)
        .map(|_| {
            (0..OUTPUTS)
                .map(|_| (0..DIMS).map(|_| 0.3 * normal(&mut rng)).collect())
                .collect()
        })
        .collect();
    let data = (0..episodes)
        .map(|i| {
            let env = i % ENVIRONMENTS;
            let n = rng.random_range(6..=20);
            let x: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..DIMS).map(|_| normal(&mut rng)).collect())
                .collect();
            let datasets = (0..OUTPUTS)
                .map(|d| {
                    let y = x
                        .iter()
                        .map(|row| {
                            row.iter()
                                .zip(&weights[env][d])
                                .map(|(a, b)| a * b)
                                .sum::<f64>()
                                + 0.1 * normal(&mut rng)
                        })
                        .collect();
                    Dataset::new(Points::from_rows(&x)?, y)
                })
                .collect::<Result<Vec<_>, gp::GpError>>()?;
            Ok(EpisodeData {
                interactions: n,
                datasets,
            })
        })
        .collect::<Result<Vec<_>, gp::GpError>>()?;
    let samples = (0..SAMPLES)
        .map(|l| {
            let env = l % ENVIRONMENTS;
            (0..OUTPUTS)
                .map(|d| GpParams {
                    weights: weights[env][d]
                        .iter()
                        .map(|w| w + 0.05 * normal(&mut rng))
                        .collect(),
                    length_scales: vec![1.5; DIMS],
                    signal_variance: 0.02,
                    noise_variance: 0.01 + 0.005 * rng.random::<f64>(),
                })
                .collect()
        })
        .collect();
    Ok((data, samples))
}

/// Peak resident memory of this process, KiB (Linux `VmHWM`).
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// A synthetic archive of `episodes` episodes, its prior samples, its
/// likelihood table and the seconds the table took.
type TimedArchive = (Vec<EpisodeData>, Vec<Vec<GpParams>>, LikelihoodTable, f64);

fn archive_with_table(episodes: usize, threads: usize) -> Result<TimedArchive> {
    let (data, samples) = synthetic(episodes, 7)?;
    let started = Instant::now();
    let table = LikelihoodTable::compute(&data, &samples, threads)?;
    Ok((data, samples, table, started.elapsed().as_secs_f64()))
}

/// The incremental clustering a fleet's archive runs (`recluster`): the
/// archive already clustered, a few new episodes, a few sweeps.
#[derive(Clone, Copy, Debug)]
pub struct Update {
    /// New episodes placed.
    pub new_episodes: usize,
    /// Sweeps from the last configuration.
    pub sweeps: usize,
}

/// Runs the benchmark and prints one line per size: from scratch, then
/// the incremental update.
pub fn run(sizes: &[usize], sweeps: usize, threads: usize, update: &Update) -> Result<()> {
    println!(
        "synthetic archives: {ENVIRONMENTS} environments, {SAMPLES} prior samples, {DIMS}-D coordinates, xy (2 outputs), {threads} threads for the table"
    );
    println!("\nfrom every episode alone, {sweeps} sweeps:");
    println!("episodes | table (s) | sweeps/s | clusters | peak RSS (MiB)");
    for &n in sizes {
        let (data, samples, table, table_s) = archive_with_table(n, threads)?;
        let config = GibbsConfig {
            sweeps,
            seed: 1,
            ..GibbsConfig::default()
        };
        let mut sampler = Clustering::new(&table, &data, &samples, config)?;
        let started = Instant::now();
        let run = sampler.run()?;
        let per_sweep = started.elapsed().as_secs_f64() / sweeps.max(1) as f64;
        println!(
            "{n} | {table_s:.2} | {:.3} | {} | {:.0}",
            1.0 / per_sweep,
            run.clusters(),
            peak_rss_kib().map_or(f64::NAN, |k| k as f64 / 1024.0)
        );
    }
    println!(
        "\nincremental (a fleet's re-clustering): the archive clustered by environment, {} new episodes placed, {} sweeps; the table is over every episode, as the archive computes it:",
        update.new_episodes, update.sweeps
    );
    println!(
        "episodes | table (s) | sweeps (s) | total (s) | episodes clustered per second | clusters"
    );
    for &n in sizes {
        let total = n + update.new_episodes;
        let (data, samples, table, table_s) = archive_with_table(total, threads)?;
        let config = GibbsConfig {
            seed: 1,
            ..GibbsConfig::default()
        };
        // The synthetic episode i comes from environment i % ENVIRONMENTS:
        // the converged configuration a running archive holds.
        let start: Vec<Option<usize>> = (0..total)
            .map(|i| (i < n).then_some(i % ENVIRONMENTS))
            .collect();
        let mut sampler = Clustering::new(&table, &data, &samples, config)?;
        let started = Instant::now();
        let run = sampler.run_from(&start, update.sweeps)?;
        let sweeps_s = started.elapsed().as_secs_f64();
        println!(
            "{total} | {table_s:.2} | {sweeps_s:.2} | {:.2} | {:.0} | {}",
            table_s + sweeps_s,
            total as f64 / (table_s + sweeps_s),
            run.clusters()
        );
    }
    Ok(())
}
