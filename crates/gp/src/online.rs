//! Online conditioning over a fixed candidate set.
//!
//! Most of the time colearn conditions on observations of gaits from a fixed
//! repertoire and needs the posterior of *every* gait after each one. The
//! [`OnlineGp`] is built around that: a candidate set of `P` points fixed at
//! construction, observations that are candidate indices (or arbitrary
//! points), and the posterior mean and variance of all candidates kept up to
//! date after every observation.
//!
//! With `Sigma_n = L L^T` the training covariance of `n` observations, the
//! model stores, preallocated for `capacity` observations:
//!
//! - `L` (packed rows, `O(capacity^2)`),
//! - `V = L^{-1} K(X, C)`, the whitened cross covariances with the
//!   candidates, `n x P`, one contiguous row of `P` per observation (that is
//!   the `P x n` cross matrix stored column-major),
//! - per output `b = L^{-1} (y - m(X))`.
//!
//! Appending observation `x*` costs `O(n^2 + P n)`:
//! `l = L^{-1} k(X, x*)`, `d = sqrt(k(x*, x*) + noise - l.l)`,
//! the new row of `V` is `(k(C, x*) - V^T l) / d` (`n` contiguous axpys of
//! length `P`), then `mean += b_new * v_new`, `variance -= v_new^2`, and the
//! running log marginal likelihood gains `-b_new^2/2 - ln d - ln(2 pi)/2`
//! (so the mixture weights of Eq. 53 are `O(1)` per cluster per step).
//!
//! Several outputs may share one kernel and noise (RTE: dx and dy): they
//! share `L`, `V` and the variance and cost one extra axpy each. Outputs with
//! their own kernels (the mixture's clusters) need one `OnlineGp` each.
//!
//! Storage never grows: a full model returns [`GpError::CapacityExceeded`].
//! Jitter: only the base jitter of the [`JitterPolicy`] is applied (online
//! conditioning cannot re-factorise the past); a non-positive new pivot is
//! [`GpError::NotPositiveDefinite`] and leaves the model unchanged.

use crate::data::Points;
use crate::error::{GpError, Result, check_finite, check_len, check_positive};
use crate::kernel::{Kernel, profile_in_place, sq_dist, sq_dist_soa};
use crate::likelihood::GpModel;
use crate::mean::MeanFunction;
use crate::noise::NoiseModel;
use crate::numerics::{JitterPolicy, LN_2PI, dot};

/// How to build an [`OnlineGp`]: plain data.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OnlineConfig {
    /// Kernel shared by all outputs.
    pub kernel: Kernel,
    /// Noise shared by all outputs.
    pub noise: NoiseModel,
    /// Jitter policy (only `base` is used online).
    pub jitter: JitterPolicy,
    /// One prior mean per output (at least one).
    pub means: Vec<MeanFunction>,
    /// Maximum number of observations; all storage is allocated up front.
    pub capacity: usize,
    /// Optional noise scale per candidate (Eq. 43), used by
    /// [`OnlineGp::observe`].
    pub candidate_noise_scale: Option<Vec<f64>>,
}

impl OnlineConfig {
    /// One output with the kernel, mean, noise and jitter of `model`.
    pub fn from_model(model: &GpModel, capacity: usize) -> Self {
        Self {
            kernel: model.kernel.clone(),
            noise: model.noise,
            jitter: model.jitter,
            means: vec![model.mean.clone()],
            capacity,
            candidate_noise_scale: None,
        }
    }

    /// Several outputs sharing one kernel and noise.
    pub fn shared(
        kernel: Kernel,
        noise: NoiseModel,
        means: Vec<MeanFunction>,
        capacity: usize,
    ) -> Self {
        Self {
            kernel,
            noise,
            jitter: JitterPolicy::default(),
            means,
            capacity,
            candidate_noise_scale: None,
        }
    }
}

/// A GP (or several sharing a kernel) conditioned one observation at a time,
/// with the posterior over a fixed candidate set always up to date.
#[derive(Debug, Clone)]
pub struct OnlineGp {
    config: OnlineConfig,
    dim: usize,
    n_cand: usize,
    n: usize,
    candidates: Points,
    cand_scaled: Vec<f64>,
    cand_soa: Vec<f64>,
    obs_scaled: Vec<f64>,
    obs_candidate: Vec<Option<usize>>,
    chol: Vec<f64>,
    cross: Vec<f64>,
    prior_mean: Vec<f64>,
    mean: Vec<f64>,
    variance: Vec<f64>,
    beta: Vec<f64>,
    lml: Vec<f64>,
    scratch_k: Vec<f64>,
    scratch_x: Vec<f64>,
    scratch_raw: Vec<f64>,
    scratch_b: Vec<f64>,
}

impl OnlineGp {
    /// Builds the model over `candidates` and computes the prior of every
    /// candidate. Allocates all storage for `config.capacity` observations.
    pub fn new(config: OnlineConfig, candidates: Points) -> Result<Self> {
        config.kernel.validate()?;
        config.noise.validate()?;
        config.jitter.validate()?;
        config.kernel.check_dim(candidates.dim())?;
        if config.means.is_empty() {
            return Err(GpError::Empty { what: "outputs" });
        }
        if candidates.is_empty() {
            return Err(GpError::Empty { what: "candidates" });
        }
        if config.capacity == 0 {
            return Err(GpError::Empty { what: "capacity" });
        }
        let dim = candidates.dim();
        let n_cand = candidates.len();
        if let Some(s) = &config.candidate_noise_scale {
            check_len(s.len(), n_cand, "candidate noise scale")?;
            for &v in s {
                check_positive(v, "candidate noise scale")?;
            }
        }
        let n_out = config.means.len();
        let mut prior_mean = Vec::with_capacity(n_out * n_cand);
        for m in &config.means {
            m.validate(dim)?;
            for c in 0..n_cand {
                prior_mean.push(m.value(candidates.row(c), Some(c))?);
            }
        }
        let mut cand_scaled = Vec::new();
        config
            .kernel
            .scale_points(candidates.as_slice(), &mut cand_scaled);
        let mut cand_soa = vec![0.0; n_cand * dim];
        for (j, c) in cand_scaled.chunks_exact(dim).enumerate() {
            for (k, v) in c.iter().enumerate() {
                cand_soa[k * n_cand + j] = *v;
            }
        }
        let cap = config.capacity;
        let var = config.kernel.signal_variance;
        Ok(Self {
            cand_soa,
            dim,
            n_cand,
            n: 0,
            cand_scaled,
            obs_scaled: vec![0.0; cap * dim],
            obs_candidate: vec![None; cap],
            chol: vec![0.0; cap * (cap + 1) / 2],
            cross: vec![0.0; cap * n_cand],
            mean: prior_mean.clone(),
            prior_mean,
            variance: vec![var; n_cand],
            beta: vec![0.0; cap * n_out],
            lml: vec![0.0; n_out],
            scratch_k: vec![0.0; cap],
            scratch_x: vec![0.0; dim],
            scratch_raw: vec![0.0; dim],
            scratch_b: vec![0.0; n_out],
            candidates,
            config,
        })
    }

    /// Observes candidate `candidate` with one target per output.
    pub fn observe(&mut self, candidate: usize, targets: &[f64]) -> Result<()> {
        let scale = self
            .config
            .candidate_noise_scale
            .as_ref()
            .and_then(|s| s.get(candidate))
            .copied()
            .unwrap_or(1.0);
        self.observe_scaled(candidate, targets, scale)
    }

    /// Observes candidate `candidate` with noise scale `noise_scale` (the
    /// observation's own, as Eq. 43's D when it depends on what was
    /// observed) instead of the candidate's.
    pub fn observe_scaled(
        &mut self,
        candidate: usize,
        targets: &[f64],
        noise_scale: f64,
    ) -> Result<()> {
        if candidate >= self.n_cand {
            return Err(GpError::IndexOutOfRange {
                index: candidate,
                len: self.n_cand,
            });
        }
        check_positive(noise_scale, "noise scale")?;
        let d = self.dim;
        self.scratch_x
            .copy_from_slice(&self.cand_scaled[candidate * d..(candidate + 1) * d]);
        self.append(Some(candidate), noise_scale, targets)
    }

    /// Observes an arbitrary point (not in the candidate set) with noise
    /// scale `noise_scale` (1 for Eq. 2). Errors if a mean uses a table.
    pub fn observe_point(
        &mut self,
        point: &[f64],
        targets: &[f64],
        noise_scale: f64,
    ) -> Result<()> {
        check_len(point.len(), self.dim, "point")?;
        check_finite(point, "point")?;
        check_positive(noise_scale, "noise scale")?;
        self.scratch_raw.copy_from_slice(point);
        for ((s, p), l) in self
            .scratch_x
            .iter_mut()
            .zip(point)
            .zip(&self.config.kernel.length_scales)
        {
            *s = p / l;
        }
        self.append(None, noise_scale, targets)
    }

    /// Appends the point whose scaled coordinates are in `scratch_x` (raw
    /// coordinates: the candidate's, or `scratch_raw` when `index` is None).
    fn append(&mut self, index: Option<usize>, scale: f64, targets: &[f64]) -> Result<()> {
        let n = self.n;
        let cap = self.config.capacity;
        if n == cap {
            return Err(GpError::CapacityExceeded { capacity: cap });
        }
        let n_out = self.config.means.len();
        check_len(targets.len(), n_out, "targets (one per output)")?;
        check_finite(targets, "targets")?;
        let d = self.dim;
        let var = self.config.kernel.signal_variance;
        let kind = self.config.kernel.kind;
        let x = &self.scratch_x;
        let raw: &[f64] = match index {
            Some(c) => self.candidates.row(c),
            None => &self.scratch_raw,
        };

        // Residuals of the new point under each prior mean (may fail: table).
        for (o, m) in self.config.means.iter().enumerate() {
            self.scratch_b[o] = targets[o] - m.value(raw, index)?;
        }
        // l = L^{-1} k(X, x*), using the packed rows of L.
        let l = &mut self.scratch_k[..n];
        for (i, li) in l.iter_mut().enumerate() {
            *li = sq_dist(&self.obs_scaled[i * d..(i + 1) * d], x);
        }
        profile_in_place(kind, var, l);
        for i in 0..n {
            let row = &self.chol[i * (i + 1) / 2..i * (i + 1) / 2 + i + 1];
            l[i] = (l[i] - dot(&row[..i], &l[..i])) / row[i];
        }
        let diag = var * (1.0 + self.config.jitter.base) + self.config.noise.variance_at(scale);
        let d2 = diag - dot(l, l);
        let pivot_ok = d2.is_finite() && d2 > 4.0 * f64::EPSILON * diag;
        if !pivot_ok {
            return Err(GpError::NotPositiveDefinite {
                jitter: self.config.jitter.base * var,
            });
        }
        let piv = d2.sqrt();
        for o in 0..n_out {
            let b = &self.beta[o * cap..o * cap + n];
            self.scratch_b[o] = (self.scratch_b[o] - dot(l, b)) / piv;
        }

        // Nothing can fail from here on: commit.
        let start = n * (n + 1) / 2;
        self.chol[start..start + n].copy_from_slice(l);
        self.chol[start + n] = piv;
        self.obs_scaled[n * d..(n + 1) * d].copy_from_slice(x);
        self.obs_candidate[n] = index;

        let p = self.n_cand;
        let (prev, rest) = self.cross.split_at_mut(n * p);
        let row = &mut rest[..p];
        sq_dist_soa(&self.cand_soa, x, p, row);
        profile_in_place(kind, var, row);
        update_row(prev, l, row, p);
        let inv = 1.0 / piv;
        row.iter_mut().for_each(|v| *v *= inv);
        for (s, v) in self.variance.iter_mut().zip(row.iter()) {
            *s = (*s - v * v).max(0.0);
        }
        for o in 0..n_out {
            let b = self.scratch_b[o];
            self.beta[o * cap + n] = b;
            for (m, v) in self.mean[o * p..(o + 1) * p].iter_mut().zip(row.iter()) {
                *m += b * v;
            }
            self.lml[o] += -0.5 * b * b - piv.ln() - 0.5 * LN_2PI;
        }
        self.n = n + 1;
        Ok(())
    }

    /// Keeps only the first `len` observations (no-op if `len >= len()`),
    /// recomputing the candidate posterior and the log likelihoods from the
    /// stored factors in `O(P len)`: an exact undo, e.g. for what-if queries.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.n {
            return;
        }
        self.n = len;
        let p = self.n_cand;
        let cap = self.config.capacity;
        self.mean.copy_from_slice(&self.prior_mean);
        self.variance.fill(self.config.kernel.signal_variance);
        let mut log_piv = 0.0;
        for i in 0..len {
            let row = &self.cross[i * p..(i + 1) * p];
            for (s, v) in self.variance.iter_mut().zip(row) {
                *s = (*s - v * v).max(0.0);
            }
            log_piv += self.chol[i * (i + 1) / 2 + i].ln();
        }
        for o in 0..self.config.means.len() {
            let beta = &self.beta[o * cap..o * cap + len];
            let mean = &mut self.mean[o * p..(o + 1) * p];
            for (i, &b) in beta.iter().enumerate() {
                for (m, v) in mean.iter_mut().zip(&self.cross[i * p..(i + 1) * p]) {
                    *m += b * v;
                }
            }
            self.lml[o] = -0.5 * dot(beta, beta) - log_piv - 0.5 * len as f64 * LN_2PI;
        }
    }

    /// Forgets every observation (storage is kept).
    pub fn reset(&mut self) {
        self.n = 0;
        self.mean.copy_from_slice(&self.prior_mean);
        self.variance.fill(self.config.kernel.signal_variance);
        self.lml.fill(0.0);
    }

    /// Posterior mean of every candidate for output `output`.
    pub fn mean(&self, output: usize) -> Result<&[f64]> {
        self.check_output(output)?;
        Ok(&self.mean[output * self.n_cand..(output + 1) * self.n_cand])
    }

    fn check_output(&self, output: usize) -> Result<()> {
        if output < self.config.means.len() {
            Ok(())
        } else {
            Err(GpError::IndexOutOfRange {
                index: output,
                len: self.config.means.len(),
            })
        }
    }

    /// Posterior latent variance of every candidate (shared by all outputs).
    pub fn variance(&self) -> &[f64] {
        &self.variance
    }

    /// Running `ln p(y_1..n | theta)` of output `output` (0 before any data).
    pub fn log_marginal_likelihood(&self, output: usize) -> Result<f64> {
        self.check_output(output)?;
        Ok(self.lml[output])
    }

    /// Sum of the running log marginal likelihoods over outputs (Eq. 42).
    pub fn total_log_marginal_likelihood(&self) -> f64 {
        self.lml.iter().sum()
    }

    /// Number of observations so far.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True before the first observation.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Maximum number of observations.
    pub fn capacity(&self) -> usize {
        self.config.capacity
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.config.means.len()
    }

    /// The candidate set.
    pub fn candidates(&self) -> &Points {
        &self.candidates
    }

    /// Candidate index of each observation (`None` for arbitrary points).
    pub fn observed_candidates(&self) -> &[Option<usize>] {
        &self.obs_candidate[..self.n]
    }

    /// The configuration the model was built from.
    pub fn config(&self) -> &OnlineConfig {
        &self.config
    }
}

crate::numerics::simd_dispatch!(
    /// `row -= sum_i l_i * prev[i]`, rows of length `p`, four rows per pass so
    /// `row` is loaded and stored once per four source rows.
    fn update_row(prev: &[f64], l: &[f64], row: &mut [f64], p: usize) => update_row_impl
);

#[inline(always)]
fn update_row_impl(prev: &[f64], l: &[f64], row: &mut [f64], p: usize) {
    let n = l.len();
    let mut i = 0;
    while i + 4 <= n {
        let (a0, a1, a2, a3) = (l[i], l[i + 1], l[i + 2], l[i + 3]);
        let r0 = &prev[i * p..(i + 1) * p];
        let r1 = &prev[(i + 1) * p..(i + 2) * p];
        let r2 = &prev[(i + 2) * p..(i + 3) * p];
        let r3 = &prev[(i + 3) * p..(i + 4) * p];
        for j in 0..p {
            row[j] -= a0 * r0[j] + a1 * r1[j] + a2 * r2[j] + a3 * r3[j];
        }
        i += 4;
    }
    while i < n {
        let a = l[i];
        for (r, v) in row.iter_mut().zip(&prev[i * p..(i + 1) * p]) {
            *r -= a * v;
        }
        i += 1;
    }
}
