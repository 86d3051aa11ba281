//! The collapsed Gibbs sampler over episodes (Sec. II-C, IV-D; Eq. 9, 13-16,
//! 44-47).
//!
//! Every episode i is resampled in turn given the others: cluster j with
//! probability proportional to n_{-i,j} p(y_i | j) and a new cluster to
//! alpha p(y_i | new) (Eq. 9, 13), where, with S_j(l) the summed log
//! likelihood of j's episodes under prior sample l:
//! - a small cluster (fewer than the threshold's interactions without i)
//!   integrates over the samples, each weighted by how well it explains j
//!   (Eq. 44-45): log sum_l exp(ll_i(l) + S_j(l)) - log sum_l exp(S_j(l));
//! - a large one uses one parameter set (Eq. 46): the kernel and noise of
//!   the sample that best explains j (argmax S_j) and mean weights refitted
//!   over j's episodes by GLS (Eq. 47);
//! - a new cluster averages over the samples (Eq. 44, second line).
//!
//! After every sweep the configuration's log posterior (Eq. 16, each term
//! with i in its cluster; the constant Gamma(alpha)/Gamma(alpha + n)
//! dropped) is computed and the best configuration kept. The sampler is
//! sequential and draws from one seeded ChaCha8 stream, so a seed gives the
//! same clustering on any thread count.

use std::collections::HashMap;

use dynamics::GpParams;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::likelihood::{EpisodeData, LikelihoodTable, OutputStats, gls};
use crate::{DpmmError, Result};

/// Sec. V-D: "the concentration parameter alpha is 1".
pub const ALPHA: f64 = 1.0;
/// Sec. V-D: "We then performed 200 Gibbs sweeps".
pub const SWEEPS: usize = 200;
/// Sec. VI-B: Fig. 17 runs "20 more sweeps" after adding an episode: the
/// incremental clustering's sweeps from the last configuration.
pub const UPDATE_SWEEPS: usize = 20;
/// Sec. V-D: "the threshold of the data size to apply posterior convergence
/// is set to 30" (interactions).
pub const LARGE_THRESHOLD: usize = 30;

/// The sampler's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GibbsConfig {
    /// CRP concentration.
    pub alpha: f64,
    /// Sweeps to run.
    pub sweeps: usize,
    /// A cluster of at least this many interactions (without the episode
    /// being placed) is large.
    pub large_threshold: usize,
    /// Seed of the sampler's stream.
    pub seed: u64,
}

impl Default for GibbsConfig {
    fn default() -> Self {
        Self {
            alpha: ALPHA,
            sweeps: SWEEPS,
            large_threshold: LARGE_THRESHOLD,
            seed: 0,
        }
    }
}

/// What a run found.
#[derive(Clone, Debug, PartialEq)]
pub struct GibbsRun {
    /// The best configuration: each episode's cluster, labels 0, 1, ... in
    /// order of first appearance.
    pub assignment: Vec<usize>,
    /// Its log posterior (Eq. 16).
    pub log_posterior: f64,
    /// The log posterior after every sweep (of the configuration then).
    pub trace: Vec<f64>,
}

impl GibbsRun {
    /// Clusters in the best configuration.
    pub fn clusters(&self) -> usize {
        self.assignment.iter().copied().max().map_or(0, |m| m + 1)
    }
}

#[derive(Clone, Debug)]
struct Cluster {
    /// Changes whenever the membership does: the key of the large-cluster
    /// fit cache (hashing member lists would cost O(members) per lookup).
    version: u64,
    members: Vec<usize>,
    interactions: usize,
    sum: Vec<f64>,
}

/// A large cluster's parameter set: the sample whose kernel it uses and
/// the GLS weights per output.
type LargeFit = (usize, Vec<DVector<f64>>);

/// The sampler over one archive's episodes.
#[derive(Debug)]
pub struct Clustering<'a> {
    table: &'a LikelihoodTable,
    episodes: &'a [EpisodeData],
    samples: &'a [Vec<GpParams>],
    config: GibbsConfig,
    stats: HashMap<(usize, usize), Vec<OutputStats>>,
    fits: HashMap<u64, Option<LargeFit>>,
    next_version: u64,
    cancel: Option<&'a std::sync::atomic::AtomicBool>,
}

/// `gp::log_sum_exp` over an iterator: the sweep's hot loop sums
/// `ll_i(l) + S_j(l)` for every cluster without collecting it into a slice.
fn log_sum_exp(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + values.map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// ln Gamma(n) for a positive integer n: ln (n - 1)!.
fn ln_gamma_int(n: usize) -> f64 {
    (2..n).map(|k| (k as f64).ln()).sum()
}

impl<'a> Clustering<'a> {
    /// A sampler over `episodes` with their likelihood `table` under
    /// `samples` (each sample's parameters per output).
    pub fn new(
        table: &'a LikelihoodTable,
        episodes: &'a [EpisodeData],
        samples: &'a [Vec<GpParams>],
        config: GibbsConfig,
    ) -> Result<Self> {
        if table.episodes() != episodes.len() || table.samples() != samples.len() {
            return Err(DpmmError::Invalid(format!(
                "a {}x{} likelihood table for {} episodes and {} samples",
                table.episodes(),
                table.samples(),
                episodes.len(),
                samples.len()
            )));
        }
        if samples.is_empty() {
            return Err(DpmmError::Invalid("no prior samples".into()));
        }
        if !(config.alpha.is_finite() && config.alpha > 0.0) {
            return Err(DpmmError::Invalid(format!(
                "alpha {} is not positive",
                config.alpha
            )));
        }
        Ok(Self {
            table,
            episodes,
            samples,
            config,
            stats: HashMap::new(),
            fits: HashMap::new(),
            next_version: 0,
            cancel: None,
        })
    }

    /// Stops the sweeps early once `flag` is set (a serving archive shutting
    /// down): the run returns the best configuration of the sweeps done, or
    /// [`DpmmError::Cancelled`] if none was.
    pub fn with_cancel(mut self, flag: &'a std::sync::atomic::AtomicBool) -> Self {
        self.cancel = Some(flag);
        self
    }

    fn bump(&mut self) -> u64 {
        self.next_version += 1;
        self.next_version
    }

    fn cluster_of(&mut self, members: Vec<usize>) -> Cluster {
        let mut sum = vec![0.0; self.table.samples()];
        let mut interactions = 0;
        for &k in &members {
            for (s, v) in sum.iter_mut().zip(self.table.row(k)) {
                *s += v;
            }
            interactions += self.episodes[k].interactions;
        }
        Cluster {
            version: self.bump(),
            members,
            interactions,
            sum,
        }
    }

    fn stats(&mut self, episode: usize, sample: usize) -> Result<&Vec<OutputStats>> {
        if !self.stats.contains_key(&(episode, sample)) {
            let s = self.episodes[episode]
                .datasets
                .iter()
                .zip(&self.samples[sample])
                .map(|(d, p)| OutputStats::new(d, p))
                .collect::<Result<Vec<_>>>()?;
            self.stats.insert((episode, sample), s);
        }
        Ok(&self.stats[&(episode, sample)])
    }

    /// The kernel sample and GLS weights of a large cluster (Eq. 46-47),
    /// `None` if the GLS system is singular.
    fn large_fit(
        &mut self,
        version: u64,
        members: &[usize],
        sum: &[f64],
    ) -> Result<Option<LargeFit>> {
        if let Some(fit) = self.fits.get(&version) {
            return Ok(fit.clone());
        }
        let best = (0..sum.len())
            .max_by(|&a, &b| sum[a].total_cmp(&sum[b]))
            .unwrap_or(0);
        let outputs = self.samples[best].len();
        let Some(dims) = self.samples[best].first().map(|p| p.weights.len()) else {
            return Ok(None);
        };
        let mut xx = vec![DMatrix::zeros(dims, dims); outputs];
        let mut xy = vec![DVector::zeros(dims); outputs];
        for &k in members {
            let stats = self.stats(k, best)?;
            for d in 0..outputs {
                stats[d].accumulate(&mut xx[d], &mut xy[d]);
            }
        }
        let weights: Option<Vec<DVector<f64>>> =
            (0..outputs).map(|d| gls(&xx[d], &xy[d])).collect();
        let fit = weights.map(|w| (best, w));
        if self.fits.len() > 100_000 {
            self.fits.clear();
        }
        self.fits.insert(version, fit.clone());
        Ok(fit)
    }

    /// log p(y_i | `cluster`) (Eq. 44-46); `None` is the new cluster. The
    /// sweeps call it with i out of the cluster; Eq. 16 with i in it.
    fn log_predictive(&mut self, i: usize, cluster: Option<&Cluster>) -> Result<f64> {
        let (members, interactions, sum, version) = match cluster {
            Some(c) => (&c.members[..], c.interactions, &c.sum[..], c.version),
            None => (&[][..], 0, &[][..], 0),
        };
        let row = self.table.row(i);
        if members.is_empty() {
            let l = row.len() as f64;
            return Ok(log_sum_exp(row.iter().copied()) - l.ln());
        }
        if interactions >= self.config.large_threshold
            && let Some((sample, weights)) = self.large_fit(version, members, sum)?
        {
            let stats = self.stats(i, sample)?;
            return Ok(stats
                .iter()
                .zip(&weights)
                .map(|(s, w)| s.log_likelihood(w))
                .sum());
        }
        Ok(log_sum_exp(row.iter().zip(sum).map(|(a, b)| a + b)) - log_sum_exp(sum.iter().copied()))
    }

    /// log p(y_i | the cluster of `members`) as a sweep scores it (i should
    /// not be among them): Eq. 44-46 for a given cluster, for diagnostics
    /// and for checking the sampler against an independent one.
    pub fn log_predictive_given(&mut self, i: usize, members: &[usize]) -> Result<f64> {
        if i >= self.episodes.len() || members.iter().any(|&k| k >= self.episodes.len() || k == i) {
            return Err(DpmmError::Invalid(format!(
                "episode {i} is among {members:?}, or one of them is not among {} episodes",
                self.episodes.len()
            )));
        }
        let cluster = (!members.is_empty()).then(|| self.cluster_of(members.to_vec()));
        self.log_predictive(i, cluster.as_ref())
    }

    /// Eq. 16's log posterior of `clusters` (each term with i included).
    fn log_posterior(&mut self, clusters: &[Cluster]) -> Result<f64> {
        let alpha_ln = self.config.alpha.ln();
        let mut total = 0.0;
        for c in clusters {
            total += alpha_ln + ln_gamma_int(c.members.len());
            for &i in &c.members {
                total += self.log_predictive_within(i, c)?;
            }
        }
        Ok(total)
    }

    /// log p(y_i | its cluster, with i in it): the same terms as
    /// [`Self::log_predictive`], over members that include i.
    fn log_predictive_within(&mut self, i: usize, c: &Cluster) -> Result<f64> {
        self.log_predictive(i, Some(c))
    }

    /// Runs the configured sweeps from every episode alone.
    pub fn run(&mut self) -> Result<GibbsRun> {
        let start: Vec<Option<usize>> = (0..self.episodes.len()).map(Some).collect();
        self.run_from(&start, self.config.sweeps)
    }

    /// Runs `sweeps` sweeps from `start` (each episode's cluster label;
    /// `None` places it alone): incremental clustering.
    pub fn run_from(&mut self, start: &[Option<usize>], sweeps: usize) -> Result<GibbsRun> {
        let n = self.episodes.len();
        if start.len() != n {
            return Err(DpmmError::Invalid(format!(
                "{} starting labels for {n} episodes",
                start.len()
            )));
        }
        let mut labels: Vec<usize> = Vec::new();
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (i, s) in start.iter().enumerate() {
            match s.and_then(|l| labels.iter().position(|&x| x == l)) {
                Some(g) => groups[g].push(i),
                None => {
                    if let Some(l) = s {
                        labels.push(*l);
                    } else {
                        labels.push(usize::MAX - i);
                    }
                    groups.push(vec![i]);
                }
            }
        }
        let mut clusters: Vec<Cluster> = groups.into_iter().map(|g| self.cluster_of(g)).collect();
        let mut of: Vec<usize> = vec![0; n];
        for (c, cl) in clusters.iter().enumerate() {
            for &i in &cl.members {
                of[i] = c;
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        // Algorithm 2: the best of the configurations the sweeps reach (the
        // start is no sample: with zero sweeps it is all there is).
        let mut best = (f64::NEG_INFINITY, compact(&of));
        if sweeps == 0 {
            best.0 = self.log_posterior(&clusters)?;
        }
        let mut trace = Vec::with_capacity(sweeps);
        let mut logp: Vec<f64> = Vec::new();
        for _ in 0..sweeps {
            if self
                .cancel
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
            {
                if trace.is_empty() {
                    return Err(DpmmError::Cancelled);
                }
                break;
            }
            for i in 0..n {
                // Take i out of its cluster.
                let c = of[i];
                let cl = &mut clusters[c];
                cl.members.retain(|&k| k != i);
                cl.version = self.next_version + 1;
                self.next_version += 1;
                cl.interactions -= self.episodes[i].interactions;
                for (s, v) in cl.sum.iter_mut().zip(self.table.row(i)) {
                    *s -= v;
                }
                if cl.members.is_empty() {
                    clusters.remove(c);
                    for o in of.iter_mut() {
                        if *o > c {
                            *o -= 1;
                        }
                    }
                }
                // Score every cluster and a new one.
                logp.clear();
                for cl in &clusters {
                    let lp = self.log_predictive(i, Some(cl))?;
                    logp.push((cl.members.len() as f64).ln() + lp);
                }
                let new = self.log_predictive(i, None)?;
                logp.push(self.config.alpha.ln() + new);
                let pick = sample_log(&logp, &mut rng);
                if pick == clusters.len() {
                    clusters.push(self.cluster_of(vec![i]));
                } else {
                    let version = self.bump();
                    let cl = &mut clusters[pick];
                    cl.version = version;
                    let at = cl.members.partition_point(|&k| k < i);
                    cl.members.insert(at, i);
                    cl.interactions += self.episodes[i].interactions;
                    for (s, v) in cl.sum.iter_mut().zip(self.table.row(i)) {
                        *s += v;
                    }
                }
                of[i] = pick;
            }
            let lp = self.log_posterior(&clusters)?;
            trace.push(lp);
            if lp > best.0 {
                best = (lp, compact(&of));
            }
        }
        Ok(GibbsRun {
            assignment: best.1,
            log_posterior: best.0,
            trace,
        })
    }
}

/// Labels renumbered 0, 1, ... in order of first appearance.
fn compact(of: &[usize]) -> Vec<usize> {
    let mut seen: Vec<usize> = Vec::new();
    of.iter()
        .map(|c| {
            seen.iter().position(|s| s == c).unwrap_or_else(|| {
                seen.push(*c);
                seen.len() - 1
            })
        })
        .collect()
}

/// Draws an index with probability proportional to exp(logp).
fn sample_log(logp: &[f64], rng: &mut ChaCha8Rng) -> usize {
    let max = logp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weights: Vec<f64> = logp.iter().map(|l| (l - max).exp()).collect();
    let total: f64 = weights.iter().sum();
    let mut u = rng.random::<f64>() * total;
    for (k, w) in weights.iter().enumerate() {
        if u < *w {
            return k;
        }
        u -= w;
    }
    weights.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Episodes of two environments; samples 0-3 explain the first well,
    /// 4-7 the second, each episode's likelihood noisy by up to `noise` nats.
    fn two_environments_with(
        noise: f64,
    ) -> (LikelihoodTable, Vec<EpisodeData>, Vec<Vec<GpParams>>) {
        let (episodes, samples) = (12, 8);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let values: Vec<f64> = (0..episodes)
            .flat_map(|i| {
                let env = i % 2;
                (0..samples)
                    .map(|l| {
                        let good = (l / 4) == env;
                        (if good { -10.0 } else { -40.0 }) + noise * rng.random::<f64>()
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let table = LikelihoodTable::from_values(episodes, samples, values).unwrap();
        let data = (0..episodes)
            .map(|_| EpisodeData {
                // Small clusters only: this tests Eq. 44-45.
                interactions: 2,
                datasets: Vec::new(),
            })
            .collect();
        let params = vec![Vec::new(); samples];
        (table, data, params)
    }

    fn two_environments() -> (LikelihoodTable, Vec<EpisodeData>, Vec<Vec<GpParams>>) {
        two_environments_with(1.0)
    }

    #[test]
    fn two_clearly_different_environments_do_not_merge() {
        let (table, data, params) = two_environments();
        for seed in 0..3 {
            let config = GibbsConfig {
                sweeps: 30,
                seed,
                ..GibbsConfig::default()
            };
            let run = Clustering::new(&table, &data, &params, config)
                .unwrap()
                .run()
                .unwrap();
            let truth: Vec<usize> = (0..12).map(|i| i % 2).collect();
            assert_eq!(run.clusters(), 2, "seed {seed}: {:?}", run.assignment);
            assert_eq!(
                crate::metrics::adjusted_rand_index(&truth, &run.assignment),
                1.0
            );
        }
    }

    #[test]
    fn incremental_sweeps_place_new_episodes_into_the_existing_clusters() {
        // Samples that explain an environment do so equally well: no
        // episode prefers one of them.
        let (table, data, params) = two_environments_with(0.01);
        // The first ten episodes clustered already; the last two are new.
        let start: Vec<Option<usize>> = (0..12).map(|i| (i < 10).then_some(i % 2 + 7)).collect();
        let config = GibbsConfig {
            seed: 2,
            ..GibbsConfig::default()
        };
        let run = Clustering::new(&table, &data, &params, config)
            .unwrap()
            .run_from(&start, 50)
            .unwrap();
        let truth: Vec<usize> = (0..12).map(|i| i % 2).collect();
        assert_eq!(run.trace.len(), 50);
        assert_eq!(
            crate::metrics::adjusted_rand_index(&truth, &run.assignment),
            1.0,
            "{:?} {:?}",
            run.assignment,
            run.trace
        );
    }

    #[test]
    fn a_cancelled_run_stops_before_its_sweeps() {
        let (table, data, params) = two_environments();
        let flag = std::sync::atomic::AtomicBool::new(true);
        let result = Clustering::new(&table, &data, &params, GibbsConfig::default())
            .unwrap()
            .with_cancel(&flag)
            .run();
        assert!(matches!(result, Err(DpmmError::Cancelled)), "{result:?}");
    }

    #[test]
    fn the_same_seed_gives_the_same_clustering() {
        let (table, data, params) = two_environments();
        let run = |seed| {
            let config = GibbsConfig {
                sweeps: 10,
                seed,
                ..GibbsConfig::default()
            };
            Clustering::new(&table, &data, &params, config)
                .unwrap()
                .run()
                .unwrap()
        };
        assert_eq!(run(4), run(4));
    }
}
