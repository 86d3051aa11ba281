//! Episode likelihoods: every episode's log likelihood under every prior
//! sample (Eq. 42, summed over the representation's outputs), precomputed
//! once because it does not change between sweeps; and an episode's
//! sufficient statistics under one kernel and noise, from which its log
//! likelihood under any mean weights and the GLS weights of a cluster
//! (Eq. 47) follow without another factorisation.

use std::io::Write;

use dynamics::{Baseline, DistortionBasis, EpisodeId, GpParams, NoiseEpsilons, Representation};
use gp::Dataset;
use gp::numerics::LN_2PI;
use nalgebra::{DMatrix, DVector};

use crate::observation::{self, Observed, outputs_of};
use crate::{DpmmError, Result, gp_error};

/// The jitter the gp crate adds to every training covariance, relative to
/// the signal variance (`gp::JitterPolicy`'s base), so both paths agree
/// when no escalation is needed.
const JITTER: f64 = 1e-10;
/// Like the gp crate's batch factorisations, a covariance that does not
/// factorise gets ten times the jitter, up to this (relative).
const MAX_JITTER: f64 = 1e-6;

/// One episode as the clustering sees it: its data set per output of the
/// representation.
#[derive(Clone, Debug)]
pub struct EpisodeData {
    /// Interactions in the episode.
    pub interactions: usize,
    /// One data set per output.
    pub datasets: Vec<Dataset>,
}

impl EpisodeData {
    /// The episode of `observed` interactions in `representation`.
    pub fn new(
        basis: &DistortionBasis,
        baselines: &[Baseline],
        observed: &[Observed],
        representation: Representation,
        eps: &NoiseEpsilons,
    ) -> Result<Self> {
        if observed.is_empty() {
            return Err(DpmmError::Invalid("an episode without interactions".into()));
        }
        Self::with_scales(
            basis,
            baselines,
            &observation::NoiseScales::new(baselines, eps),
            observed,
            representation,
        )
    }

    /// [`EpisodeData::new`] with the noise scales given.
    pub fn with_scales(
        basis: &DistortionBasis,
        baselines: &[Baseline],
        scales: &observation::NoiseScales,
        observed: &[Observed],
        representation: Representation,
    ) -> Result<Self> {
        if observed.is_empty() {
            return Err(DpmmError::Invalid("an episode without interactions".into()));
        }
        Ok(Self {
            interactions: observed.len(),
            datasets: outputs_of(representation)
                .map(|o| observation::dataset_with(basis, baselines, scales, observed, o))
                .collect::<Result<_>>()?,
        })
    }
}

/// log p(y_i | theta_l) of every episode i under every sample l.
#[derive(Clone, Debug, PartialEq)]
pub struct LikelihoodTable {
    episodes: usize,
    samples: usize,
    values: Vec<f64>,
}

impl LikelihoodTable {
    /// Computes the table on `threads` threads: `samples[l]` holds sample
    /// l's parameters per output of the representation.
    pub fn compute(
        episodes: &[EpisodeData],
        samples: &[Vec<GpParams>],
        threads: usize,
    ) -> Result<Self> {
        let models = samples
            .iter()
            .map(|s| s.iter().map(observation::model).collect::<Result<Vec<_>>>())
            .collect::<Result<Vec<_>>>()?;
        let rows = parallel::map_ordered(
            episodes,
            threads,
            || Ok(gp::Workspace::new()),
            |ws, i, e| {
                models
                    .iter()
                    .map(|outputs| {
                        outputs
                            .iter()
                            .zip(&e.datasets)
                            .map(|(m, d)| {
                                m.log_marginal_likelihood_with(d, ws)
                                    .map_err(gp_error(format!("likelihood of episode {i}")))
                            })
                            .sum::<Result<f64>>()
                    })
                    .collect::<Result<Vec<f64>>>()
            },
        )?;
        Ok(Self {
            episodes: episodes.len(),
            samples: samples.len(),
            values: rows.into_iter().flatten().collect(),
        })
    }

    /// A table of given values (row-major, episodes x samples): synthetic
    /// archives for tests and benchmarks.
    pub fn from_values(episodes: usize, samples: usize, values: Vec<f64>) -> Result<Self> {
        if values.len() != episodes * samples || values.iter().any(|v| !v.is_finite()) {
            return Err(DpmmError::Invalid(format!(
                "{} values for {episodes} x {samples}, or a non-finite one",
                values.len()
            )));
        }
        Ok(Self {
            episodes,
            samples,
            values,
        })
    }

    /// Appends `more`'s rows (episodes added to an archive whose rows are
    /// kept): both must be over the same samples.
    pub fn extend(&mut self, more: LikelihoodTable) -> Result<()> {
        if more.samples != self.samples && more.episodes > 0 {
            return Err(DpmmError::Invalid(format!(
                "rows over {} samples added to a table over {}",
                more.samples, self.samples
            )));
        }
        self.episodes += more.episodes;
        self.values.extend(more.values);
        Ok(())
    }

    /// An empty table over `samples` samples.
    pub fn empty(samples: usize) -> Self {
        Self {
            episodes: 0,
            samples,
            values: Vec::new(),
        }
    }

    /// Episodes (rows).
    pub fn episodes(&self) -> usize {
        self.episodes
    }

    /// Samples (columns).
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Episode i's log likelihoods under every sample.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.samples..(i + 1) * self.samples]
    }

    /// Every row, in order.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.values
            .chunks_exact(self.samples.max(1))
            .take(self.episodes)
    }

    /// Writes the table as CSV: one row per episode, its id first, then one
    /// column per sample.
    pub fn write_csv<W: Write>(&self, ids: &[EpisodeId], mut out: W) -> std::io::Result<()> {
        write!(out, "episode")?;
        for l in 0..self.samples {
            write!(out, ",sample_{l}")?;
        }
        writeln!(out)?;
        for (i, id) in ids.iter().enumerate().take(self.episodes) {
            write!(out, "{id}")?;
            for v in self.row(i) {
                write!(out, ",{v}")?;
            }
            writeln!(out)?;
        }
        out.flush()
    }
}

/// An episode's output under one kernel and noise: with Sigma its
/// covariance, y its distortions and X its coordinates, y' Sigma^-1 y,
/// X' Sigma^-1 y, X' Sigma^-1 X and log det Sigma.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputStats {
    n: usize,
    yy: f64,
    xy: DVector<f64>,
    xx: DMatrix<f64>,
    log_det: f64,
}

impl OutputStats {
    /// The statistics of `data` under `params`' kernel and noise (its
    /// weights are not used).
    pub fn new(data: &Dataset, params: &GpParams) -> Result<Self> {
        let model = observation::model(params)?;
        let (n, d) = (data.len(), data.inputs().dim());
        let scale = data.noise_scale();
        // The kernel once per pair (it is symmetric), the diagonal's noise
        // and jitter added per attempt.
        let mut kernel = DMatrix::zeros(n, n);
        for a in 0..n {
            for b in 0..=a {
                let v = model
                    .kernel
                    .eval(data.inputs().row(a), data.inputs().row(b));
                kernel[(a, b)] = v;
                kernel[(b, a)] = v;
            }
        }
        let covariance = |jitter: f64| {
            let mut c = kernel.clone();
            for a in 0..n {
                c[(a, a)] += model.noise.variance_at(scale.map_or(1.0, |s| s[a]))
                    + jitter * params.signal_variance;
            }
            c
        };
        let mut jitter = JITTER;
        let chol = loop {
            if let Some(c) = covariance(jitter).cholesky() {
                break c;
            }
            jitter *= 10.0;
            if jitter > MAX_JITTER {
                return Err(DpmmError::Invalid(
                    "an episode covariance is not positive definite".into(),
                ));
            }
        };
        let log_det = 2.0
            * chol
                .l_dirty()
                .diagonal()
                .iter()
                .map(|v| v.ln())
                .sum::<f64>();
        let y = DVector::from_column_slice(data.targets());
        let x = DMatrix::from_fn(n, d, |a, c| data.inputs().row(a)[c]);
        let (sy, sx) = (chol.solve(&y), chol.solve(&x));
        Ok(Self {
            n,
            yy: y.dot(&sy),
            xy: x.transpose() * &sy,
            xx: x.transpose() * sx,
            log_det,
        })
    }

    /// log p(y | weights w, this kernel and noise) (Eq. 42 for one output).
    pub fn log_likelihood(&self, w: &DVector<f64>) -> f64 {
        let quad = self.yy - 2.0 * w.dot(&self.xy) + w.dot(&(&self.xx * w));
        -0.5 * quad - 0.5 * self.log_det - 0.5 * self.n as f64 * LN_2PI
    }

    /// Writes n, y'S^-1y, log det S, X'S^-1y and the upper triangle of
    /// X'S^-1X (row by row) into `out` (`crate::stats`' packed entry).
    pub(crate) fn pack(&self, out: &mut [f64]) {
        let d = self.xy.len();
        out[0] = self.n as f64;
        out[1] = self.yy;
        out[2] = self.log_det;
        out[3..3 + d].copy_from_slice(self.xy.as_slice());
        let mut k = 3 + d;
        for a in 0..d {
            for b in a..d {
                out[k] = self.xx[(a, b)];
                k += 1;
            }
        }
    }

    /// Adds this episode's terms to the GLS sums of Eq. 47.
    pub fn accumulate(&self, xx: &mut DMatrix<f64>, xy: &mut DVector<f64>) {
        *xx += &self.xx;
        *xy += &self.xy;
    }
}

/// The GLS weights (Eq. 47) from summed statistics; `None` if singular.
pub fn gls(xx: &DMatrix<f64>, xy: &DVector<f64>) -> Option<DVector<f64>> {
    xx.clone().cholesky().map(|c| c.solve(xy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gp::Points;

    #[test]
    fn the_statistics_give_the_gp_crates_likelihood() {
        let inputs =
            Points::from_rows(&[[0.0, 1.0], [0.5, -0.2], [1.5, 0.3], [-1.0, 0.8]]).unwrap();
        let data = Dataset::new(inputs, vec![0.3, -0.1, 0.4, 0.05])
            .unwrap()
            .with_noise_scale(vec![1.0, 2.0, 0.5, 1.0])
            .unwrap();
        let params = GpParams {
            weights: vec![0.2, -0.3],
            length_scales: vec![0.7, 1.3],
            signal_variance: 0.5,
            noise_variance: 0.02,
        };
        let want = observation::model(&params)
            .unwrap()
            .log_marginal_likelihood(&data)
            .unwrap();
        let stats = OutputStats::new(&data, &params).unwrap();
        let got = stats.log_likelihood(&DVector::from_vec(params.weights.clone()));
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}
