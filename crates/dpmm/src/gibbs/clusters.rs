//! The sampler's state: the clusters of a configuration, with what each
//! needs to score an episode kept up to date as episodes come and go, so
//! that moving an episode costs the same whatever the archive's size.
//!
//! A cluster keeps its members, interaction count and S_j(l) (its summed
//! log likelihood under every prior sample, Eq. 45) as running sums, and,
//! while it is large, its Eq. 47 GLS sums under its best sample
//! ([`GlsSums`], an add or subtract per move) with the weights they give
//! and the normaliser log sum_l exp S_j(l), both cached until the
//! membership changes. Clusters sit in slots in the order they were made,
//! an emptied slot left vacant until the sweep ends, so scoring visits them
//! in the order the paper's sampler (and this one before it) did, and
//! removing one renumbers nothing.

use dynamics::GpParams;
use nalgebra::DVector;

use super::log_sum_exp;
use crate::Result;
use crate::likelihood::{EpisodeData, LikelihoodTable};
use crate::stats::{GlsSums, StatsColumns};

/// What a run does not change: the archive, its likelihood table and the
/// prior samples.
#[derive(Clone, Copy, Debug)]
pub(super) struct Archive<'a> {
    pub table: &'a LikelihoodTable,
    pub episodes: &'a [EpisodeData],
    pub samples: &'a [Vec<GpParams>],
    pub large_threshold: usize,
    /// Recompute a large cluster's GLS sums from its members at every
    /// change, as the sampler did before its sums were running (the
    /// baseline `archive-proc bench-cluster` measures against).
    pub resum_on_change: bool,
}

impl Archive<'_> {
    /// The sample that explains `sum` best (argmax S_j(l); the last of
    /// equal ones).
    pub fn best_sample(sum: &[f64]) -> usize {
        (0..sum.len())
            .max_by(|&a, &b| sum[a].total_cmp(&sum[b]))
            .unwrap_or(0)
    }
}

/// A large cluster's parameter set: its best sample and the GLS weights
/// per output (Eq. 46-47).
pub(super) type LargeFit = (usize, Vec<DVector<f64>>);

/// One cluster.
#[derive(Clone, Debug)]
pub(super) struct Cluster {
    pub members: Vec<usize>,
    pub interactions: usize,
    pub sum: Vec<f64>,
    /// The GLS sums under a sample, kept while the cluster is large.
    gls: Option<(usize, GlsSums)>,
    /// The cached fit: `None` until asked for since the last change.
    fit: Option<Option<LargeFit>>,
    /// The cached log sum_l exp S_j(l).
    norm: Option<f64>,
}

impl Cluster {
    fn empty(samples: usize) -> Self {
        Self {
            members: Vec::new(),
            interactions: 0,
            sum: vec![0.0; samples],
            gls: None,
            fit: None,
            norm: None,
        }
    }

    fn changed(&mut self, large_threshold: usize) {
        self.fit = None;
        self.norm = None;
        if self.interactions < large_threshold {
            self.gls = None;
        }
    }

    /// Recomputes the GLS sums from the members (bounding the running
    /// sums' rounding), if it keeps them.
    pub fn resum(&mut self, archive: &Archive, stats: &mut StatsColumns) -> Result<()> {
        if let Some((sample, _)) = self.gls {
            self.gls = Some((sample, self.summed(sample, archive, stats)?));
            self.fit = None;
        }
        Ok(())
    }

    fn summed(
        &self,
        sample: usize,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<GlsSums> {
        let mut sums = stats.zero_sums();
        for &k in &self.members {
            stats.accumulate(k, sample, 1.0, &mut sums, archive.episodes, archive.samples)?;
        }
        Ok(sums)
    }

    /// The cluster's Eq. 46-47 parameters if it is large (`None` if it is
    /// small, or if its GLS system is singular).
    pub fn large_fit(
        &mut self,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<Option<&LargeFit>> {
        if self.interactions < archive.large_threshold {
            return Ok(None);
        }
        if self.fit.is_none() {
            let best = Archive::best_sample(&self.sum);
            let fit = if archive.samples[best].is_empty() {
                None
            } else {
                if archive.resum_on_change || self.gls.as_ref().is_none_or(|(s, _)| *s != best) {
                    self.gls = Some((best, self.summed(best, archive, stats)?));
                }
                self.gls
                    .as_ref()
                    .and_then(|(_, sums)| sums.weights())
                    .map(|w| (best, w))
            };
            self.fit = Some(fit);
        }
        Ok(self.fit.as_ref().and_then(Option::as_ref))
    }

    /// If the cluster is large, the sum over its members of log p(y_i |
    /// the cluster) (Eq. 46, each with i in it: Eq. 16's terms).
    pub fn large_log_likelihood(
        &mut self,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<Option<f64>> {
        if self.large_fit(archive, stats)?.is_none() {
            return Ok(None);
        }
        let Some(Some((sample, weights))) = &self.fit else {
            return Ok(None);
        };
        stats
            .sum_log_likelihood(
                &self.members,
                *sample,
                weights,
                archive.episodes,
                archive.samples,
            )
            .map(Some)
    }

    /// log p(y_i | this cluster) (Eq. 44-46): with i out of it as the
    /// sweeps score it, or in it as Eq. 16 does.
    pub fn log_predictive(
        &mut self,
        i: usize,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<f64> {
        if let Some((sample, weights)) = self.large_fit(archive, stats)? {
            return stats.log_likelihood(i, *sample, weights, archive.episodes, archive.samples);
        }
        let norm = *self
            .norm
            .get_or_insert_with(|| log_sum_exp(self.sum.iter().copied()));
        let row = archive.table.row(i);
        Ok(log_sum_exp(row.iter().zip(&self.sum).map(|(a, b)| a + b)) - norm)
    }
}

/// The clusters of a configuration.
#[derive(Clone, Debug)]
pub(super) struct ClusterSet {
    slots: Vec<Option<Cluster>>,
    /// Each episode's slot.
    of: Vec<usize>,
    /// Each episode's index in its cluster's members.
    at: Vec<usize>,
}

impl ClusterSet {
    /// The configuration of `groups` (each a list of episodes).
    pub fn new(groups: Vec<Vec<usize>>, archive: &Archive) -> Self {
        let n = archive.episodes.len();
        let mut set = Self {
            slots: Vec::with_capacity(groups.len()),
            of: vec![usize::MAX; n],
            at: vec![usize::MAX; n],
        };
        for group in groups {
            let slot = set.slots.len();
            set.slots
                .push(Some(Cluster::empty(archive.table.samples())));
            for i in group {
                set.add(i, slot, archive);
            }
        }
        set
    }

    fn add(&mut self, i: usize, slot: usize, archive: &Archive) {
        let c = self.slots[slot].as_mut().expect("a live slot");
        self.of[i] = slot;
        self.at[i] = c.members.len();
        c.members.push(i);
        c.interactions += archive.episodes[i].interactions;
        for (s, v) in c.sum.iter_mut().zip(archive.table.row(i)) {
            *s += v;
        }
    }

    /// The live clusters, mutably, in slot order.
    pub fn live_mut(&mut self) -> impl Iterator<Item = (usize, &mut Cluster)> {
        self.slots
            .iter_mut()
            .enumerate()
            .filter_map(|(s, c)| c.as_mut().map(|c| (s, c)))
    }

    /// Takes episode i out of its cluster, vacating the slot if it empties.
    pub fn remove(&mut self, i: usize, archive: &Archive, stats: &mut StatsColumns) -> Result<()> {
        let slot = self.of[i];
        let c = self.slots[slot].as_mut().expect("a live slot");
        let at = self.at[i];
        c.members.swap_remove(at);
        if let Some(&moved) = c.members.get(at) {
            self.at[moved] = at;
        }
        c.interactions -= archive.episodes[i].interactions;
        for (s, v) in c.sum.iter_mut().zip(archive.table.row(i)) {
            *s -= v;
        }
        if let Some((sample, sums)) = c.gls.as_mut() {
            stats.accumulate(i, *sample, -1.0, sums, archive.episodes, archive.samples)?;
        }
        c.changed(archive.large_threshold);
        if c.members.is_empty() {
            self.slots[slot] = None;
        }
        self.of[i] = usize::MAX;
        Ok(())
    }

    /// Puts episode i (out of every cluster) into the cluster in `slot`,
    /// or into a new one if `slot` is `None`.
    pub fn insert(
        &mut self,
        i: usize,
        slot: Option<usize>,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<()> {
        let slot = slot.unwrap_or_else(|| {
            self.slots
                .push(Some(Cluster::empty(archive.table.samples())));
            self.slots.len() - 1
        });
        self.add(i, slot, archive);
        let c = self.slots[slot].as_mut().expect("a live slot");
        if let Some((sample, sums)) = c.gls.as_mut() {
            stats.accumulate(i, *sample, 1.0, sums, archive.episodes, archive.samples)?;
        }
        c.changed(archive.large_threshold);
        Ok(())
    }

    /// Drops the vacant slots (between sweeps: it renumbers the slots, not
    /// their order).
    pub fn compact(&mut self) {
        let mut renumber = vec![usize::MAX; self.slots.len()];
        let mut next = 0;
        for (s, c) in self.slots.iter().enumerate() {
            if c.is_some() {
                renumber[s] = next;
                next += 1;
            }
        }
        self.slots.retain(Option::is_some);
        for o in &mut self.of {
            if *o != usize::MAX {
                *o = renumber[*o];
            }
        }
    }

    /// Each episode's cluster, labels 0, 1, ... in order of first
    /// appearance.
    pub fn assignment(&self) -> Vec<usize> {
        let mut label = vec![usize::MAX; self.slots.len()];
        let mut next = 0;
        self.of
            .iter()
            .map(|&s| {
                if label[s] == usize::MAX {
                    label[s] = next;
                    next += 1;
                }
                label[s]
            })
            .collect()
    }

    /// Episode i's slot.
    pub fn slot_of(&self, i: usize) -> usize {
        self.of[i]
    }

    /// The cluster in `slot`, mutably.
    pub fn get_mut(&mut self, slot: usize) -> &mut Cluster {
        self.slots[slot].as_mut().expect("a live slot")
    }

    /// Moves `episodes` (all in other clusters) into the cluster in `slot`,
    /// or into a new one if `slot` is `None`.
    pub fn move_all(
        &mut self,
        episodes: &[usize],
        slot: Option<usize>,
        archive: &Archive,
        stats: &mut StatsColumns,
    ) -> Result<()> {
        let Some((&first, rest)) = episodes.split_first() else {
            return Ok(());
        };
        self.remove(first, archive, stats)?;
        self.insert(first, slot, archive, stats)?;
        let slot = self.of[first];
        for &i in rest {
            self.remove(i, archive, stats)?;
            self.insert(i, Some(slot), archive, stats)?;
        }
        Ok(())
    }
}
