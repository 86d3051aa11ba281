//! Every episode's sufficient statistics under the kernels the large
//! clusters use (Eq. 46-47), computed once per (episode, sample) and packed.
//!
//! A large cluster's model is its best sample's kernel and noise with mean
//! weights refitted by GLS over its episodes (Eq. 47). Its episodes are
//! independent draws of that GP (Eq. 42's product over episodes), so what
//! the cluster needs of an episode is X' Sigma^-1 X, X' Sigma^-1 y,
//! y' Sigma^-1 y and log det Sigma ([`OutputStats`]): the cluster's GLS sums
//! are sums of these, as small as the mean's weights whatever the cluster's
//! size, and an episode joining or leaving it adds or subtracts its terms
//! (a rank-k update) instead of a refit over the members. This module keeps
//! those statistics: one column per sample, allocated when a large cluster
//! first uses that sample, each entry computed when first asked for (the
//! sweeps' need) or in bulk on several threads ([`StatsColumns::fill`], the
//! same numbers whatever the thread count).

use dynamics::GpParams;
use nalgebra::{DMatrix, DVector};

use crate::Result;
use crate::likelihood::{EpisodeData, OutputStats};

/// Where an output's statistics sit in an episode's packed entry.
#[derive(Clone, Copy, Debug)]
struct Layout {
    offset: usize,
    dims: usize,
}

/// f64s of one output's packed statistics: n, y'S^-1y, log det S, X'S^-1y
/// and the upper triangle of X'S^-1X.
fn packed_len(dims: usize) -> usize {
    3 + dims + dims * (dims + 1) / 2
}

/// Every episode's statistics under one sample, packed.
#[derive(Clone, Debug)]
struct Column {
    values: Vec<f64>,
    done: Vec<bool>,
}

/// The packed statistics of the episodes under the samples in use.
#[derive(Debug)]
pub struct StatsColumns {
    layout: Vec<Layout>,
    stride: usize,
    columns: Vec<Option<Column>>,
    threads: usize,
}

impl StatsColumns {
    /// Columns under `samples` (each sample's parameters per output, all
    /// samples of the same dimensions), bulk fills on `threads` threads.
    pub fn new(samples: &[Vec<GpParams>], threads: usize) -> Self {
        let mut layout = Vec::new();
        let mut offset = 0;
        if let Some(first) = samples.first() {
            for p in first {
                let dims = p.weights.len();
                layout.push(Layout { offset, dims });
                offset += packed_len(dims);
            }
        }
        Self {
            layout,
            stride: offset,
            columns: vec![None; samples.len()],
            threads: threads.max(1),
        }
    }

    /// Bytes held by the allocated columns.
    pub fn bytes(&self) -> usize {
        self.columns
            .iter()
            .flatten()
            .map(|c| c.values.len() * 8 + c.done.len())
            .sum()
    }

    /// Drops the columns of every sample not in `keep`.
    pub fn retain(&mut self, keep: impl Fn(usize) -> bool) {
        for (l, c) in self.columns.iter_mut().enumerate() {
            if !keep(l) {
                *c = None;
            }
        }
    }

    /// Threads of the bulk fills.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Bulk fills on `threads` threads from now on.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Whether these columns can serve `samples` (the same count and
    /// dimensions).
    pub fn fits(&self, samples: &[Vec<GpParams>]) -> bool {
        let other = Self::new(samples, 1);
        self.columns.len() == samples.len()
            && self.stride == other.stride
            && self.layout.len() == other.layout.len()
    }

    /// Sample `sample`'s column over `episodes` episodes: made, or grown
    /// (an archive whose episodes are appended keeps its columns: entry i
    /// is episode i's whatever came after it).
    fn column(&mut self, sample: usize, episodes: usize) -> &mut Column {
        let stride = self.stride;
        let column = self.columns[sample].get_or_insert_with(|| Column {
            values: Vec::new(),
            done: Vec::new(),
        });
        if column.done.len() < episodes {
            column.values.resize(episodes * stride, 0.0);
            column.done.resize(episodes, false);
        }
        column
    }

    fn pack(&self, stats: &[OutputStats], into: &mut [f64]) {
        for (s, l) in stats.iter().zip(&self.layout) {
            let out = &mut into[l.offset..l.offset + packed_len(l.dims)];
            s.pack(out);
        }
    }

    /// Makes sure the statistics of `episode` under `sample` are computed.
    fn ensure(
        &mut self,
        episode: usize,
        sample: usize,
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
    ) -> Result<()> {
        let n = episodes.len();
        if self.column(sample, n).done[episode] {
            return Ok(());
        }
        let stats = compute(&episodes[episode], &samples[sample])?;
        let stride = self.stride;
        let mut buffer = vec![0.0; stride];
        self.pack(&stats, &mut buffer);
        let column = self.column(sample, n);
        column.values[episode * stride..(episode + 1) * stride].copy_from_slice(&buffer);
        column.done[episode] = true;
        Ok(())
    }

    /// Computes the missing statistics of `which` episodes under `sample`
    /// on the configured threads.
    pub fn fill(
        &mut self,
        sample: usize,
        which: &[usize],
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
    ) -> Result<()> {
        let n = episodes.len();
        let missing: Vec<usize> = {
            let column = self.column(sample, n);
            which.iter().copied().filter(|&i| !column.done[i]).collect()
        };
        if missing.is_empty() {
            return Ok(());
        }
        let params = &samples[sample];
        let packed = parallel::map_ordered(
            &missing,
            self.threads,
            || Ok(()),
            |(), _, &i| {
                let stats = compute(&episodes[i], params)?;
                let mut buffer = vec![0.0; self.stride];
                self.pack(&stats, &mut buffer);
                Ok::<_, crate::DpmmError>(buffer)
            },
        )?;
        let stride = self.stride;
        let column = self.column(sample, n);
        for (&i, buffer) in missing.iter().zip(packed) {
            column.values[i * stride..(i + 1) * stride].copy_from_slice(&buffer);
            column.done[i] = true;
        }
        Ok(())
    }

    fn entry(&self, episode: usize, sample: usize) -> &[f64] {
        let column = self.columns[sample]
            .as_ref()
            .expect("ensured before it is read");
        &column.values[episode * self.stride..(episode + 1) * self.stride]
    }

    /// log p(y_episode | `sample`'s kernel and noise, mean weights
    /// `weights` per output) (Eq. 42, Eq. 46).
    pub fn log_likelihood(
        &mut self,
        episode: usize,
        sample: usize,
        weights: &[DVector<f64>],
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
    ) -> Result<f64> {
        self.ensure(episode, sample, episodes, samples)?;
        let entry = self.entry(episode, sample);
        Ok(self
            .layout
            .iter()
            .zip(weights)
            .map(|(l, w)| unpacked_log_likelihood(&entry[l.offset..], l.dims, w))
            .sum())
    }

    /// The sum over `members` of [`Self::log_likelihood`], in their order
    /// (Eq. 16's terms of a large cluster).
    pub fn sum_log_likelihood(
        &mut self,
        members: &[usize],
        sample: usize,
        weights: &[DVector<f64>],
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
    ) -> Result<f64> {
        let missing: Vec<usize> = {
            let column = self.column(sample, episodes.len());
            members
                .iter()
                .copied()
                .filter(|&i| !column.done[i])
                .collect()
        };
        for i in missing {
            self.ensure(i, sample, episodes, samples)?;
        }
        let column = self.columns[sample].as_ref().expect("ensured");
        let mut total = 0.0;
        for &i in members {
            let entry = &column.values[i * self.stride..(i + 1) * self.stride];
            let mut one = 0.0;
            for (l, w) in self.layout.iter().zip(weights) {
                one += unpacked_log_likelihood(&entry[l.offset..], l.dims, w);
            }
            total += one;
        }
        Ok(total)
    }

    /// Adds `sign` times the episode's GLS terms (Eq. 47) under `sample`
    /// to the sums.
    pub fn accumulate(
        &mut self,
        episode: usize,
        sample: usize,
        sign: f64,
        sums: &mut GlsSums,
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
    ) -> Result<()> {
        self.ensure(episode, sample, episodes, samples)?;
        let entry = self.entry(episode, sample);
        for ((l, xx), xy) in self.layout.iter().zip(&mut sums.xx).zip(&mut sums.xy) {
            let e = &entry[l.offset..];
            let d = l.dims;
            for a in 0..d {
                xy[a] += sign * e[3 + a];
            }
            let mut k = 3 + d;
            for a in 0..d {
                for b in a..d {
                    let v = sign * e[k];
                    xx[(a, b)] += v;
                    if a != b {
                        xx[(b, a)] += v;
                    }
                    k += 1;
                }
            }
        }
        Ok(())
    }

    /// Empty GLS sums of the layout's outputs.
    pub fn zero_sums(&self) -> GlsSums {
        GlsSums {
            xx: self
                .layout
                .iter()
                .map(|l| DMatrix::zeros(l.dims, l.dims))
                .collect(),
            xy: self.layout.iter().map(|l| DVector::zeros(l.dims)).collect(),
        }
    }
}

/// A cluster's Eq. 47 sums per output: sum_i X_i' Sigma_i^-1 X_i and
/// sum_i X_i' Sigma_i^-1 y_i.
#[derive(Clone, Debug, PartialEq)]
pub struct GlsSums {
    /// Per output, the summed X' Sigma^-1 X.
    pub xx: Vec<DMatrix<f64>>,
    /// Per output, the summed X' Sigma^-1 y.
    pub xy: Vec<DVector<f64>>,
}

impl GlsSums {
    /// The GLS weights per output (Eq. 47); `None` if a system is singular.
    pub fn weights(&self) -> Option<Vec<DVector<f64>>> {
        self.xx
            .iter()
            .zip(&self.xy)
            .map(|(xx, xy)| crate::likelihood::gls(xx, xy))
            .collect()
    }
}

fn compute(episode: &EpisodeData, params: &[GpParams]) -> Result<Vec<OutputStats>> {
    episode
        .datasets
        .iter()
        .zip(params)
        .map(|(d, p)| OutputStats::new(d, p))
        .collect()
}

/// [`OutputStats::log_likelihood`] on a packed entry.
fn unpacked_log_likelihood(e: &[f64], d: usize, w: &DVector<f64>) -> f64 {
    let (n, yy, log_det) = (e[0], e[1], e[2]);
    let mut quad = yy;
    for a in 0..d {
        quad -= 2.0 * w[a] * e[3 + a];
    }
    let mut k = 3 + d;
    for a in 0..d {
        for b in a..d {
            let v = e[k] * w[a] * w[b];
            quad += if a == b { v } else { 2.0 * v };
            k += 1;
        }
    }
    -0.5 * quad - 0.5 * log_det - 0.5 * n * gp::numerics::LN_2PI
}
