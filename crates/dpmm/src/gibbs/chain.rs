//! A running chain of the sampler: the configuration, the stream, and the
//! sweep that moves it (which episodes it visits, each visit's Gibbs update,
//! the split-merge proposals, Eq. 16 after it).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::clusters::{Archive, ClusterSet};
use super::{Clustering, STATS_BUDGET_BYTES, Visits};
use crate::likelihood::LikelihoodTable;
use crate::{DpmmError, Result};

/// Old episodes grouped by the prior sample their likelihood row peaks at:
/// an incremental sweep's neighbours of a new episode.
#[derive(Debug)]
struct Neighbourhoods {
    /// Per sample, the old episodes whose row peaks there.
    by_sample: Vec<Vec<usize>>,
    /// Per sample, every episode whose row peaks there.
    all_by_sample: Vec<Vec<usize>>,
    /// The sample each episode's row peaks at.
    peak: Vec<usize>,
}

impl Neighbourhoods {
    fn new(table: &LikelihoodTable, start: &[Option<usize>]) -> Self {
        let mut by_sample = vec![Vec::new(); table.samples()];
        let mut all_by_sample = vec![Vec::new(); table.samples()];
        let mut peak = Vec::with_capacity(start.len());
        for (i, s) in start.iter().enumerate() {
            let best = Archive::best_sample(table.row(i));
            if s.is_some() {
                by_sample[best].push(i);
            }
            all_by_sample[best].push(i);
            peak.push(best);
        }
        Self {
            by_sample,
            all_by_sample,
            peak,
        }
    }
}

/// A running chain: the configuration and the stream.
#[derive(Debug)]
pub struct Chain<'c, 'a> {
    pub(super) sampler: &'c mut Clustering<'a>,
    pub(super) set: ClusterSet,
    pub(super) rng: ChaCha8Rng,
    visits: Visits,
    fresh: Vec<usize>,
    old: Vec<usize>,
    neighbourhoods: Option<Neighbourhoods>,
    logp: Vec<f64>,
    weights: Vec<f64>,
    slots: Vec<usize>,
    order: Vec<usize>,
    /// Episodes moved since the GLS sums were last recomputed.
    moves: usize,
    /// Split-merge proposals accepted.
    accepted_split_merges: usize,
}

impl<'c, 'a> Chain<'c, 'a> {
    /// The chain of `sampler` from `start`, its sweeps visiting `visits`
    /// ([`Clustering::chain`]).
    pub(super) fn start(
        sampler: &'c mut Clustering<'a>,
        start: &[Option<usize>],
        visits: Visits,
    ) -> Result<Self> {
        let n = sampler.archive.episodes.len();
        if start.len() != n {
            return Err(DpmmError::Invalid(format!(
                "{} starting labels for {n} episodes",
                start.len()
            )));
        }
        // Groups in order of their labels' first appearance; a None alone.
        let mut group_of: std::collections::HashMap<usize, usize> = Default::default();
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (i, s) in start.iter().enumerate() {
            match s.and_then(|l| group_of.get(&l).copied()) {
                Some(g) => groups[g].push(i),
                None => {
                    if let Some(l) = s {
                        group_of.insert(*l, groups.len());
                    }
                    groups.push(vec![i]);
                }
            }
        }
        let fresh: Vec<usize> = (0..n).filter(|&i| start[i].is_none()).collect();
        let neighbourhoods = match visits {
            Visits::Incremental {
                neighbours,
                split_merge,
                ..
            } if neighbours > 0 || split_merge > 0 => {
                Some(Neighbourhoods::new(sampler.archive.table, start))
            }
            _ => None,
        };
        let set = ClusterSet::new(groups, &sampler.archive);
        let rng = ChaCha8Rng::seed_from_u64(sampler.config.seed);
        let mut chain = Chain {
            sampler,
            set,
            rng,
            visits,
            fresh,
            old: (0..n).filter(|&i| start[i].is_some()).collect(),
            neighbourhoods,
            logp: Vec::new(),
            weights: Vec::new(),
            slots: Vec::new(),
            order: Vec::new(),
            moves: 0,
            accepted_split_merges: 0,
        };
        chain.prepare(true)?;
        Ok(chain)
    }
}

impl Chain<'_, '_> {
    /// The configuration: each episode's cluster, labels 0, 1, ... in order
    /// of first appearance.
    pub fn assignment(&self) -> Vec<usize> {
        self.set.assignment()
    }

    /// Split-merge proposals accepted so far.
    pub fn accepted_split_merges(&self) -> usize {
        self.accepted_split_merges
    }

    /// Before a sweep: the statistics it will need computed in bulk, on the
    /// sampler's threads, and the running GLS sums recomputed from the
    /// members, bounding their rounding. A full sweep does both every time
    /// (it costs what the sweep does); an incremental one at the chain's
    /// start (`initial`) and, for the sums, once as many episodes have
    /// moved as the archive holds, so that its cost stays that of its
    /// visits. The statistics' memory budget is checked before every sweep.
    fn prepare(&mut self, initial: bool) -> Result<()> {
        let Self { sampler, set, .. } = self;
        let archive = sampler.archive;
        let n = archive.episodes.len();
        let full = self.visits == Visits::All;
        let resum = initial || full || self.moves >= n;
        let everyone: Vec<usize> = if full { (0..n).collect() } else { Vec::new() };
        let mut used = Vec::new();
        for (_, c) in set.live_mut() {
            if c.interactions < archive.large_threshold {
                continue;
            }
            let best = Archive::best_sample(&c.sum);
            used.push(best);
            if initial || full {
                sampler
                    .stats
                    .fill(best, &c.members, archive.episodes, archive.samples)?;
            }
            if full {
                sampler
                    .stats
                    .fill(best, &everyone, archive.episodes, archive.samples)?;
            }
            if resum {
                c.resum(&archive, &mut sampler.stats)?;
            }
        }
        if resum {
            self.moves = 0;
        }
        if sampler.stats.bytes() > STATS_BUDGET_BYTES {
            sampler.stats.retain(|l| used.contains(&l));
        }
        Ok(())
    }

    /// The episodes this sweep visits.
    fn plan(&mut self) {
        self.order.clear();
        match self.visits {
            Visits::All => self.order.extend(0..self.sampler.archive.episodes.len()),
            Visits::Incremental {
                neighbours, random, ..
            } => {
                self.order.extend_from_slice(&self.fresh);
                if let Some(hoods) = &self.neighbourhoods {
                    for &i in &self.fresh {
                        let best = Archive::best_sample(self.sampler.archive.table.row(i));
                        let near = &hoods.by_sample[best];
                        if near.is_empty() {
                            continue;
                        }
                        for _ in 0..neighbours.min(near.len()) {
                            self.order.push(near[self.rng.random_range(0..near.len())]);
                        }
                    }
                }
                if !self.old.is_empty() {
                    for _ in 0..random.min(self.old.len()) {
                        let k = self.rng.random_range(0..self.old.len());
                        self.order.push(self.old[k]);
                    }
                }
            }
        }
    }

    /// A split-merge proposal's pair, drawn whatever the configuration: i
    /// uniformly, then j, with probability 1/2, uniformly among the other
    /// episodes whose likelihood row peaks at i's sample (likely its
    /// cluster: splits, and merges of near-duplicate clusters, whose
    /// statistics the sweeps hold), else uniformly among all others (splits
    /// of clusters that mix environments). The probability of the pair
    /// {i, j} is symmetric in them, so it cancels from the acceptance; a
    /// draw with no such j proposes nothing.
    fn split_merge_pair(&mut self) -> Option<(usize, usize)> {
        let n = self.sampler.archive.episodes.len();
        if n < 2 {
            return None;
        }
        let i = self.rng.random_range(0..n);
        if self.rng.random::<bool>() {
            let hoods = self.neighbourhoods.as_ref()?;
            let group = &hoods.all_by_sample[hoods.peak[i]];
            if group.len() < 2 {
                return None;
            }
            loop {
                let j = group[self.rng.random_range(0..group.len())];
                if j != i {
                    return Some((i, j));
                }
            }
        }
        Some((i, (i + self.rng.random_range(1..n)) % n))
    }

    /// One sweep; returns the log posterior (Eq. 16) of the configuration
    /// it reaches.
    pub fn sweep(&mut self) -> Result<f64> {
        self.plan();
        let order = std::mem::take(&mut self.order);
        for &i in &order {
            self.resample(i)?;
        }
        if let Visits::Incremental { split_merge, .. } = self.visits {
            for _ in 0..split_merge {
                if let Some((i, j)) = self.split_merge_pair() {
                    let moved = self.split_merge(i, j)?;
                    if moved > 0 {
                        self.accepted_split_merges += 1;
                        self.moves += moved;
                    }
                }
            }
        }
        self.moves += order.len();
        self.order = order;
        self.set.compact();
        self.prepare(false)?;
        self.log_posterior()
    }

    /// Resamples episode i given the others (Eq. 9, 13, 44-46).
    fn resample(&mut self, i: usize) -> Result<()> {
        let Self {
            sampler,
            set,
            logp,
            slots,
            ..
        } = self;
        let archive = sampler.archive;
        set.remove(i, &archive, &mut sampler.stats)?;
        logp.clear();
        slots.clear();
        for (slot, c) in set.live_mut() {
            let lp = c.log_predictive(i, &archive, &mut sampler.stats)?;
            logp.push((c.members.len() as f64).ln() + lp);
            slots.push(slot);
        }
        let new = sampler.new_term(i);
        logp.push(sampler.config.alpha.ln() + new);
        let pick = sample_log(logp, &mut self.weights, &mut self.rng);
        let slot = slots.get(pick).copied();
        set.insert(i, slot, &archive, &mut sampler.stats)
    }

    /// Eq. 16's log posterior of the configuration (each term with i
    /// included).
    pub fn log_posterior(&mut self) -> Result<f64> {
        let Self { sampler, set, .. } = self;
        let archive = sampler.archive;
        let alpha_ln = sampler.config.alpha.ln();
        let mut total = 0.0;
        for (_, c) in set.live_mut() {
            total += alpha_ln + sampler.ln_gamma.of(c.members.len());
            if let Some(sum) = c.large_log_likelihood(&archive, &mut sampler.stats)? {
                total += sum;
                continue;
            }
            for k in 0..c.members.len() {
                let i = c.members[k];
                total += c.log_predictive(i, &archive, &mut sampler.stats)?;
            }
        }
        Ok(total)
    }
}

/// Draws an index with probability proportional to exp(logp), with
/// `weights` as scratch.
fn sample_log(logp: &[f64], weights: &mut Vec<f64>, rng: &mut ChaCha8Rng) -> usize {
    let max = logp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    weights.clear();
    weights.extend(logp.iter().map(|l| (l - max).exp()));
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
