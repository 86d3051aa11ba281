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
//! same clustering on any thread count (threads only fill the statistics'
//! columns, [`crate::stats`]).
//!
//! A sweep visits every episode ([`Visits::All`], the paper's sweep), or,
//! for a fleet's archive that has clustered its old episodes already, only
//! the new ones and a bounded set of old ones ([`Visits::Incremental`]):
//! each visit is still an exact Gibbs update, and which episodes are visited
//! does not depend on the configuration, so the chain keeps the same
//! stationary distribution; it only mixes the old episodes more slowly.
//! Moving an episode costs the same whatever the archive's size
//! ([`clusters`]): what grows with the archive is the log posterior of
//! every sweep, one term per episode.

mod chain;
mod clusters;
mod split_merge;

use dynamics::GpParams;

use crate::likelihood::{EpisodeData, LikelihoodTable};
use crate::stats::StatsColumns;
use crate::{DpmmError, Result};
pub use chain::Chain;
use clusters::{Archive, ClusterSet};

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
/// Above this many bytes of statistics, a sweep's end drops the columns of
/// samples no large cluster uses (a project choice: with 5 coordinates and
/// two outputs a column is 369 bytes per episode, so about 290 columns of a
/// 10,000-episode archive, 29 of a 100,000-episode one).
pub const STATS_BUDGET_BYTES: usize = 1 << 30;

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

/// Which episodes a sweep visits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visits {
    /// Every episode, in index order (the paper's sweep).
    All,
    /// The new episodes (those a run starts without a cluster), then, for
    /// each, `neighbours` old episodes drawn from those whose likelihood
    /// row peaks at the same prior sample, then `random` old episodes drawn
    /// uniformly, all drawn afresh every sweep; then `split_merge`
    /// split-merge proposals ([`split_merge`]) on pairs drawn uniformly.
    Incremental {
        /// Old episodes per new one, from its neighbourhood by likelihood.
        neighbours: usize,
        /// Old episodes drawn uniformly per sweep.
        random: usize,
        /// Split-merge proposals per sweep.
        split_merge: usize,
    },
}

impl Visits {
    /// The fleet archive's incremental sweep (a project choice, see
    /// `docs/method.md`): 8 neighbours per new episode and 256 old episodes
    /// at random; no split-merge proposals (measured at 100,000 episodes:
    /// two per sweep made an update about 4 times slower, and the split they
    /// accepted lowered the ARI; see `docs/measurements.md`).
    pub const INCREMENTAL: Self = Self::Incremental {
        neighbours: 8,
        random: 256,
        split_merge: 0,
    };

    /// [`Self::INCREMENTAL`] with `split_merge` proposals per sweep.
    pub fn incremental_with_split_merge(split_merge: usize) -> Self {
        match Self::INCREMENTAL {
            Self::Incremental {
                neighbours, random, ..
            } => Self::Incremental {
                neighbours,
                random,
                split_merge,
            },
            Self::All => Self::All,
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

/// The sampler over one archive's episodes.
#[derive(Debug)]
pub struct Clustering<'a> {
    archive: Archive<'a>,
    config: GibbsConfig,
    stats: StatsColumns,
    /// log p(y_i | a new cluster), computed when first needed (NaN before).
    new_term: Vec<f64>,
    ln_gamma: LnGamma,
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

/// ln Gamma(n) for positive integers n: ln (n - 1)!, summed in the order
/// ln 2 + ln 3 + ..., kept as the running sums so far.
#[derive(Debug, Default)]
struct LnGamma {
    /// Entry n is ln Gamma(n) (entries 0 and 1 are 0).
    values: Vec<f64>,
}

impl LnGamma {
    fn of(&mut self, n: usize) -> f64 {
        if self.values.len() <= n {
            if self.values.is_empty() {
                self.values.extend([0.0, 0.0]);
            }
            for m in self.values.len()..=n {
                // ln Gamma(m) = ln Gamma(m - 1) + ln(m - 1).
                let previous = self.values[m - 1];
                self.values.push(if m >= 3 {
                    previous + ((m - 1) as f64).ln()
                } else {
                    0.0
                });
            }
        }
        self.values[n]
    }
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
            archive: Archive {
                table,
                episodes,
                samples,
                large_threshold: config.large_threshold,
                resum_on_change: false,
            },
            config,
            stats: StatsColumns::new(samples, 1),
            new_term: vec![f64::NAN; episodes.len()],
            ln_gamma: LnGamma::default(),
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

    /// Computes the large clusters' statistics on `threads` threads (the
    /// result does not depend on it).
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.stats.set_threads(threads);
        self
    }

    /// Recomputes a large cluster's Eq. 47 sums from its members whenever
    /// its membership changes, instead of keeping them as running sums:
    /// the sampler before issue 29, the same chain up to rounding, at the
    /// old cost (a baseline for benchmarks).
    pub fn resumming_on_every_change(mut self) -> Self {
        self.archive.resum_on_change = true;
        self
    }

    /// Starts from statistics a previous sampler computed
    /// ([`Self::into_stats`]) over the same samples and the same episodes
    /// in the same order, possibly with more appended since (a fleet's
    /// archive between updates); other columns are refused.
    pub fn with_stats(mut self, mut stats: StatsColumns) -> Result<Self> {
        if !stats.fits(self.archive.samples) {
            return Err(DpmmError::Invalid(
                "statistics of other prior samples".into(),
            ));
        }
        stats.set_threads(self.stats.threads());
        self.stats = stats;
        Ok(self)
    }

    /// The statistics computed, for the next sampler over this archive.
    pub fn into_stats(self) -> StatsColumns {
        self.stats
    }

    fn new_term(&mut self, i: usize) -> f64 {
        if self.new_term[i].is_nan() {
            let row = self.archive.table.row(i);
            self.new_term[i] = log_sum_exp(row.iter().copied()) - (row.len() as f64).ln();
        }
        self.new_term[i]
    }

    /// log p(y_i | the cluster of `members`) as a sweep scores it (i should
    /// not be among them): Eq. 44-46 for a given cluster, for diagnostics
    /// and for checking the sampler against an independent one.
    pub fn log_predictive_given(&mut self, i: usize, members: &[usize]) -> Result<f64> {
        let n = self.archive.episodes.len();
        if i >= n || members.iter().any(|&k| k >= n || k == i) {
            return Err(DpmmError::Invalid(format!(
                "episode {i} is among {members:?}, or one of them is not among {n} episodes"
            )));
        }
        if members.is_empty() {
            return Ok(self.new_term(i));
        }
        let mut set = ClusterSet::new(vec![members.to_vec()], &self.archive);
        let (_, c) = set.live_mut().next().expect("one cluster");
        c.log_predictive(i, &self.archive, &mut self.stats)
    }

    /// Runs the configured sweeps from every episode alone.
    pub fn run(&mut self) -> Result<GibbsRun> {
        let start: Vec<Option<usize>> = (0..self.archive.episodes.len()).map(Some).collect();
        self.run_from(&start, self.config.sweeps)
    }

    /// Runs `sweeps` sweeps over every episode from `start` (each episode's
    /// cluster label; `None` places it alone).
    pub fn run_from(&mut self, start: &[Option<usize>], sweeps: usize) -> Result<GibbsRun> {
        self.run_with(start, sweeps, Visits::All)
    }

    /// Runs `sweeps` sweeps that visit `visits` from `start` (each
    /// episode's cluster label; `None` is a new episode, placed alone).
    pub fn run_with(
        &mut self,
        start: &[Option<usize>],
        sweeps: usize,
        visits: Visits,
    ) -> Result<GibbsRun> {
        let mut chain = self.chain(start, visits)?;
        // Algorithm 2: the best of the configurations the sweeps reach (the
        // start is no sample: with zero sweeps it is all there is).
        let mut best = (f64::NEG_INFINITY, chain.assignment());
        if sweeps == 0 {
            best.0 = chain.log_posterior()?;
        }
        let mut trace = Vec::with_capacity(sweeps);
        for _ in 0..sweeps {
            if chain
                .sampler
                .cancel
                .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
            {
                if trace.is_empty() {
                    return Err(DpmmError::Cancelled);
                }
                break;
            }
            let lp = chain.sweep()?;
            trace.push(lp);
            if lp > best.0 {
                best = (lp, chain.assignment());
            }
        }
        Ok(GibbsRun {
            assignment: best.1,
            log_posterior: best.0,
            trace,
        })
    }

    /// A chain from `start` (as [`Self::run_with`]) whose sweeps visit
    /// `visits`: one sweep at a time, for runs that look at every state.
    pub fn chain<'c>(
        &'c mut self,
        start: &[Option<usize>],
        visits: Visits,
    ) -> Result<Chain<'c, 'a>> {
        Chain::start(self, start, visits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
    fn ln_gamma_is_the_sum_of_logs_in_order() {
        let mut g = LnGamma::default();
        for n in [1usize, 2, 3, 10, 7, 100, 4] {
            let want: f64 = (2..n).map(|k| (k as f64).ln()).sum();
            // Equal to the bit but for the empty sum's sign of zero.
            assert_eq!(g.of(n), want, "n = {n}");
        }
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
