//! Split-merge moves (Jain and Neal 2004; here the sequentially allocated
//! proposal of Dahl 2003): a Gibbs sweep moves one episode at a time, and
//! a large cluster's plug-in model (Eq. 46-47) fits the average of what it
//! holds, so a cluster that merged two environments early keeps each of
//! its episodes and never splits. A split-merge move proposes the split
//! (or the merge) of whole clusters at once and accepts it by
//! Metropolis-Hastings.
//!
//! Two distinct episodes i and j are drawn whatever the configuration
//! (`Chain::split_merge_pair`), so the pair's probability cancels. If they share a
//! cluster S, the split starts {i} and {j} and allocates the rest of S in
//! a random order, each to a side with probability proportional to its
//! size times its predictive; q is the product of those probabilities. If
//! they do not, the merge of their clusters is proposed, and q is the
//! probability that the same allocation would have produced the two
//! clusters as they are. Acceptance: min(1, p(new) / p(old) / q) for a
//! split, min(1, p(new) / p(old) q) for a merge.
//!
//! The target p is prequential ([`Prefix`]): a cluster's term is ln alpha +
//! ln Gamma(n_j) + sum_k ln p(y_k | the members before k, in index order),
//! each predictive Eq. 44-45 while the prefix is small and, once it is
//! large, Eq. 46-47 under the kernel of the sample that explains the whole
//! cluster best. For a cluster whose prefixes are all small this is exactly
//! its marginal under the finite-sample prior (the terms telescope to ln
//! (1/L) sum_l exp S_j(l)), whose ratios the Gibbs moves sample; for a large
//! one it keeps the plug-in's Occam factor (every episode scored by a fit
//! that has not seen it), where the members' likelihood under their own fit
//! (Eq. 16's term) favours every split. Fixing the kernel along the prefix
//! keeps its GLS sums a running sum over statistics the sweeps already
//! hold. The proposal scores with the same predictives, under the kernel of
//! the pair's union.

use nalgebra::DVector;
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::Chain;
use super::clusters::Archive;
use super::log_sum_exp;
use crate::Result;
use crate::stats::{GlsSums, StatsColumns};

/// ln(exp(a) / (exp(a) + exp(b))).
fn log_share(a: f64, b: f64) -> f64 {
    let m = a.max(b);
    a - (m + ((a - m).exp() + (b - m).exp()).ln())
}

/// A growing set of episodes scored one at a time under one kernel.
struct Prefix {
    sample: usize,
    count: usize,
    interactions: usize,
    sum: Vec<f64>,
    gls: GlsSums,
    /// Cached GLS weights and log sum_l exp S(l).
    weights: Option<Option<Vec<DVector<f64>>>>,
    norm: Option<f64>,
}

impl Prefix {
    fn new(sample: usize, stats: &StatsColumns, samples: usize) -> Self {
        Self {
            sample,
            count: 0,
            interactions: 0,
            sum: vec![0.0; samples],
            gls: stats.zero_sums(),
            weights: None,
            norm: None,
        }
    }

    /// ln p(y_k | this prefix) (Eq. 44-46; the empty prefix is Eq. 44's
    /// new cluster).
    fn log_predictive(
        &mut self,
        k: usize,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<f64> {
        if self.interactions >= archive.large_threshold {
            let weights = self.weights.get_or_insert_with(|| self.gls.weights());
            if let Some(w) = weights {
                return stats.log_likelihood(k, self.sample, w, archive.episodes, archive.samples);
            }
        }
        let norm = *self
            .norm
            .get_or_insert_with(|| log_sum_exp(self.sum.iter().copied()));
        let row = archive.table.row(k);
        Ok(log_sum_exp(row.iter().zip(&self.sum).map(|(a, b)| a + b)) - norm)
    }

    fn push(&mut self, k: usize, archive: &Archive, stats: &mut StatsColumns) -> Result<()> {
        self.count += 1;
        self.interactions += archive.episodes[k].interactions;
        for (s, v) in self.sum.iter_mut().zip(archive.table.row(k)) {
            *s += v;
        }
        stats.accumulate(
            k,
            self.sample,
            1.0,
            &mut self.gls,
            archive.episodes,
            archive.samples,
        )?;
        self.weights = None;
        self.norm = None;
        Ok(())
    }
}

/// The best sample of `members` (argmax of their summed rows).
fn best_of(members: &[usize], archive: &Archive) -> usize {
    let mut sum = vec![0.0; archive.table.samples()];
    for &k in members {
        for (s, v) in sum.iter_mut().zip(archive.table.row(k)) {
            *s += v;
        }
    }
    Archive::best_sample(&sum)
}

/// The prequential term of the cluster of `members` (module docs).
fn log_joint_term(
    members: &[usize],
    alpha_ln: f64,
    ln_gamma: f64,
    archive: &Archive,
    stats: &mut StatsColumns,
) -> Result<f64> {
    let mut order = members.to_vec();
    order.sort_unstable();
    let best = best_of(members, archive);
    // What the prefix will ask for, on the sampler's threads.
    stats.fill(best, &order, archive.episodes, archive.samples)?;
    let mut prefix = Prefix::new(best, stats, archive.table.samples());
    let mut total = alpha_ln + ln_gamma;
    for &k in &order {
        total += prefix.log_predictive(k, archive, stats)?;
        prefix.push(k, archive, stats)?;
    }
    Ok(total)
}

/// The sequential allocation of `others` to {i} and {j} under `sample`'s
/// kernel: each to the side `forced` says (a merge's reverse split) or
/// drawn. Returns the two sides and ln q.
fn allocate(
    (i, j): (usize, usize),
    others: &[usize],
    sample: usize,
    forced: Option<&dyn Fn(usize) -> bool>,
    archive: &Archive,
    stats: &mut StatsColumns,
    rng: &mut ChaCha8Rng,
) -> Result<(Vec<usize>, Vec<usize>, f64)> {
    let samples = archive.table.samples();
    let (mut a, mut b) = (
        Prefix::new(sample, stats, samples),
        Prefix::new(sample, stats, samples),
    );
    a.push(i, archive, stats)?;
    b.push(j, archive, stats)?;
    let (mut side_a, mut side_b) = (vec![i], vec![j]);
    let mut log_q = 0.0;
    for &k in others {
        let la = (a.count as f64).ln() + a.log_predictive(k, archive, stats)?;
        let lb = (b.count as f64).ln() + b.log_predictive(k, archive, stats)?;
        let to_a = match forced {
            Some(side) => side(k),
            None => rng.random::<f64>().ln() < log_share(la, lb),
        };
        if to_a {
            log_q += log_share(la, lb);
            a.push(k, archive, stats)?;
            side_a.push(k);
        } else {
            log_q += log_share(lb, la);
            b.push(k, archive, stats)?;
            side_b.push(k);
        }
    }
    Ok((side_a, side_b, log_q))
}

impl Chain<'_, '_> {
    /// One split-merge proposal for episodes i != j; the episodes it moved
    /// (0: rejected).
    pub(super) fn split_merge(&mut self, i: usize, j: usize) -> Result<usize> {
        let Self {
            sampler, set, rng, ..
        } = self;
        let archive = sampler.archive;
        let alpha_ln = sampler.config.alpha.ln();
        let (si, sj) = (set.slot_of(i), set.slot_of(j));
        let log_u = rng.random::<f64>().ln();
        let stats = &mut sampler.stats;
        let ln_gamma = &mut sampler.ln_gamma;
        let mut term = |members: &[usize], stats: &mut StatsColumns| {
            let lg = ln_gamma.of(members.len());
            log_joint_term(members, alpha_ln, lg, &archive, stats)
        };
        if si == sj {
            let members = set.get_mut(si).members.clone();
            let mut others: Vec<usize> = members
                .iter()
                .copied()
                .filter(|&k| k != i && k != j)
                .collect();
            others.shuffle(rng);
            let parent = best_of(&members, &archive);
            stats.fill(parent, &members, archive.episodes, archive.samples)?;
            let (a, b, log_q) = allocate((i, j), &others, parent, None, &archive, stats, rng)?;
            let before = term(&members, stats)?;
            let after = term(&a, stats)? + term(&b, stats)?;
            if log_u < after - before - log_q {
                set.move_all(&b, None, &archive, stats)?;
                return Ok(b.len());
            }
            return Ok(0);
        }
        let from_i = set.get_mut(si).members.clone();
        let from_j = set.get_mut(sj).members.clone();
        let merged: Vec<usize> = from_i.iter().chain(&from_j).copied().collect();
        let before = term(&from_i, stats)? + term(&from_j, stats)?;
        let after = term(&merged, stats)?;
        // ln q <= 0: a merge that fails without it fails with it.
        if log_u >= after - before {
            return Ok(0);
        }
        let mut others: Vec<usize> = merged
            .iter()
            .copied()
            .filter(|&k| k != i && k != j)
            .collect();
        others.shuffle(rng);
        let in_i: std::collections::HashSet<usize> = from_i.iter().copied().collect();
        let side = |k: usize| in_i.contains(&k);
        let parent = best_of(&merged, &archive);
        let (_, _, log_q) = allocate((i, j), &others, parent, Some(&side), &archive, stats, rng)?;
        if log_u < after - before + log_q {
            set.move_all(&from_j, Some(si), &archive, stats)?;
            return Ok(from_j.len());
        }
        Ok(0)
    }
}
