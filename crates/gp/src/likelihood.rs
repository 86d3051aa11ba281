//! The GP model (kernel + mean + noise + jitter), its log marginal likelihood
//! and the analytic gradient with respect to the log hyperparameters and the
//! mean weights.
//!
//! For one output with residual `r = y - m(X)` and `Sigma = K + sigma_n^2 D`
//! (Eq. 2, Eq. 43), the log marginal likelihood is
//!
//! `ln p(y) = -1/2 r^T Sigma^{-1} r - 1/2 ln det Sigma - n/2 ln(2 pi)`.
//!
//! Eq. 42 of the paper prints the negative of this with `ln det Sigma`
//! instead of `1/2 ln det Sigma`; that is a typo (Eq. 1 has the square root
//! of the determinant), and this crate uses the correct Gaussian density.
//! Several outputs are independent (Eq. 42 sums over them): use one model per
//! output and add the values.
//!
//! The gradient is `d ln p / d theta = 1/2 tr((a a^T - Sigma^{-1}) dSigma/dtheta)`
//! with `a = Sigma^{-1} r`, and `d ln p / d w = X^T a` for linear mean weights.

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::error::{GpError, Result};
use crate::kernel::{Kernel, KernelKind, SQRT_3, SQRT_5, profile_in_place, sq_dist};
use crate::mean::MeanFunction;
use crate::noise::NoiseModel;
use crate::numerics::{
    DenseAlgebra, JitterPolicy, LN_2PI, Nalgebra, cholesky_with_policy, dot, half_log_det,
};

/// A Gaussian-process model for one output: hyperparameters only, no data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpModel {
    /// The covariance function.
    pub kernel: Kernel,
    /// The prior mean.
    pub mean: MeanFunction,
    /// The observation noise.
    pub noise: NoiseModel,
    /// The diagonal regularisation policy.
    pub jitter: JitterPolicy,
}

/// Gradient of the log marginal likelihood, by parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LmlGradient {
    /// With respect to each linear mean weight (empty without a linear mean).
    pub weights: Vec<f64>,
    /// With respect to `ln l_d`, one per input dimension.
    pub log_length_scales: Vec<f64>,
    /// With respect to `ln alpha_0`.
    pub log_signal_variance: f64,
    /// With respect to `ln sigma_n^2`.
    pub log_noise_variance: f64,
}

impl LmlGradient {
    /// Flattened in the order of [`GpModel::parameters`].
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = self.weights.clone();
        v.extend_from_slice(&self.log_length_scales);
        v.push(self.log_signal_variance);
        v.push(self.log_noise_variance);
        v
    }
}

/// Reusable buffers for likelihood evaluations. Keep one per thread and pass
/// it to the `*_with` methods: after the first call on the largest data set,
/// evaluations allocate nothing.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    pub(crate) scaled: Vec<f64>,
    pub(crate) k: Vec<f64>,
    pub(crate) l: Vec<f64>,
    pub(crate) alpha: Vec<f64>,
    pub(crate) tmp: Vec<f64>,
    pub(crate) inv: Vec<f64>,
    pub(crate) r2: Vec<f64>,
    pub(crate) soa: Vec<f64>,
    pub(crate) row: Vec<f64>,
}

impl Workspace {
    /// An empty workspace (buffers grow on first use).
    pub fn new() -> Self {
        Self::default()
    }
}

impl GpModel {
    /// A model with the default jitter policy. Validated against the kernel's
    /// input dimension.
    pub fn new(kernel: Kernel, mean: MeanFunction, noise: NoiseModel) -> Result<Self> {
        let m = Self {
            kernel,
            mean,
            noise,
            jitter: JitterPolicy::default(),
        };
        m.validate()?;
        Ok(m)
    }

    /// Replaces the jitter policy.
    pub fn with_jitter(mut self, jitter: JitterPolicy) -> Result<Self> {
        jitter.validate()?;
        self.jitter = jitter;
        Ok(self)
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.kernel.dim()
    }

    /// Checks every part of the model.
    pub fn validate(&self) -> Result<()> {
        self.kernel.validate()?;
        self.mean.validate(self.kernel.dim())?;
        self.noise.validate()?;
        self.jitter.validate()
    }

    /// Number of entries of [`Self::parameters`].
    pub fn n_parameters(&self) -> usize {
        self.mean.n_weights() + self.dim() + 2
    }

    /// The free parameters, flattened: mean weights, `ln l_1 .. ln l_D`,
    /// `ln alpha_0`, `ln sigma_n^2`. The same order as [`LmlGradient::to_vec`].
    pub fn parameters(&self) -> Vec<f64> {
        let mut v = self.mean.weights.clone().unwrap_or_default();
        v.extend(self.kernel.length_scales.iter().map(|l| l.ln()));
        v.push(self.kernel.signal_variance.ln());
        v.push(self.noise.variance.ln());
        v
    }

    /// Sets the parameters from the layout of [`Self::parameters`].
    pub fn set_parameters(&mut self, p: &[f64]) -> Result<()> {
        crate::error::check_len(p.len(), self.n_parameters(), "parameter vector")?;
        crate::error::check_finite(p, "parameter vector")?;
        let nw = self.mean.n_weights();
        if let Some(w) = &mut self.mean.weights {
            w.copy_from_slice(&p[..nw]);
        }
        let d = self.dim();
        for (l, lp) in self.kernel.length_scales.iter_mut().zip(&p[nw..nw + d]) {
            *l = lp.exp();
        }
        self.kernel.signal_variance = p[nw + d].exp();
        self.noise.variance = p[nw + d + 1].exp();
        self.validate()
    }

    fn check_data(&self, data: &Dataset) -> Result<()> {
        self.validate()?;
        self.kernel.check_dim(data.inputs().dim())?;
        if self.mean.uses_table() && data.table_index().is_none() {
            return Err(GpError::MissingTableIndex);
        }
        Ok(())
    }

    /// Builds `Sigma`, factorises it into `ws.l`, puts the residual whitened
    /// by `L` (`z = L^{-1} r`) in `ws.alpha` and returns
    /// `(ln p(y), extra jitter)`. `ws.k` keeps the kernel matrix (upper
    /// triangle, base jitter on the diagonal, no noise).
    pub(crate) fn factorise(&self, data: &Dataset, ws: &mut Workspace) -> Result<(f64, f64)> {
        self.factorise_mean::<Nalgebra>(data, ws, true)
    }

    /// [`Self::factorise`], optionally leaving the linear part of the mean
    /// out of the residual (GLS estimates it).
    pub(crate) fn factorise_mean<A: DenseAlgebra>(
        &self,
        data: &Dataset,
        ws: &mut Workspace,
        with_weights: bool,
    ) -> Result<(f64, f64)> {
        self.check_data(data)?;
        let n = data.len();
        let d = self.dim();
        let var = self.kernel.signal_variance;
        let kind = self.kernel.kind;
        self.kernel
            .scale_points(data.inputs().as_slice(), &mut ws.scaled);
        ws.k.resize(n * n, 0.0);
        ws.l.resize(n * n, 0.0);
        ws.alpha.resize(n, 0.0);
        let diag_kernel = var * (1.0 + self.jitter.base);
        // Upper triangle, row by row (contiguous, vectorised profile).
        // The squared distances stay in ws.r2 for the gradient.
        ws.r2.resize(n * n, 0.0);
        for i in 0..n {
            let xi = &ws.scaled[i * d..(i + 1) * d];
            let r2 = &mut ws.r2[i * n + i + 1..(i + 1) * n];
            for (v, xj) in r2.iter_mut().zip(ws.scaled[(i + 1) * d..].chunks_exact(d)) {
                *v = sq_dist(xi, xj);
            }
            let row = &mut ws.k[i * n + i + 1..(i + 1) * n];
            row.copy_from_slice(r2);
            profile_in_place(kind, var, row);
            ws.k[i * n + i] = diag_kernel;
        }
        // L gets Sigma = K + noise; ws.k stays noise-free for the gradient.
        for i in 0..n {
            ws.k[i * n + i] += self.noise.variance_at(data.scale_at(i));
        }
        let extra = cholesky_with_policy::<A>(&ws.k, &mut ws.l, n, var, &self.jitter)?;
        for i in 0..n {
            ws.k[i * n + i] = diag_kernel;
        }
        let inputs = data.inputs();
        for i in 0..n {
            let mut m = self.mean.value(inputs.row(i), data.index_at(i))?;
            if !with_weights && let Some(w) = &self.mean.weights {
                m -= dot(inputs.row(i), w);
            }
            ws.alpha[i] = data.targets()[i] - m;
        }
        A::solve_lower(&ws.l, n, &mut ws.alpha);
        let lml = -0.5 * dot(&ws.alpha[..n], &ws.alpha[..n])
            - half_log_det(&ws.l, n)
            - 0.5 * n as f64 * LN_2PI;
        if !lml.is_finite() {
            return Err(GpError::NonFinite {
                what: "log marginal likelihood",
            });
        }
        Ok((lml, extra))
    }

    /// `ln p(y | theta)` of one data set (allocates a workspace; see
    /// [`Self::log_marginal_likelihood_with`] for the allocation-free path).
    pub fn log_marginal_likelihood(&self, data: &Dataset) -> Result<f64> {
        self.log_marginal_likelihood_with(data, &mut Workspace::new())
    }

    /// `ln p(y | theta)` using `ws` for scratch: the Gibbs-sampler path.
    pub fn log_marginal_likelihood_with(&self, data: &Dataset, ws: &mut Workspace) -> Result<f64> {
        self.factorise(data, ws).map(|(lml, _)| lml)
    }

    /// `ln p(y | theta)` and its gradient (see [`LmlGradient`]).
    pub fn log_marginal_likelihood_gradient(&self, data: &Dataset) -> Result<(f64, LmlGradient)> {
        let mut g = vec![0.0; self.n_parameters()];
        let lml = self.lml_gradient_into::<Nalgebra>(data, &mut Workspace::new(), &mut g)?;
        let nw = self.mean.n_weights();
        let d = self.dim();
        Ok((
            lml,
            LmlGradient {
                weights: g[..nw].to_vec(),
                log_length_scales: g[nw..nw + d].to_vec(),
                log_signal_variance: g[nw + d],
                log_noise_variance: g[nw + d + 1],
            },
        ))
    }

    /// [`Self::log_marginal_likelihood_with`] with the dense kernels of `A`
    /// (the bench's same-run baseline comparison; see
    /// [`crate::numerics::DenseAlgebra`]). Not a stable API.
    #[doc(hidden)]
    pub fn log_marginal_likelihood_with_algebra<A: DenseAlgebra>(
        &self,
        data: &Dataset,
        ws: &mut Workspace,
    ) -> Result<f64> {
        self.factorise_mean::<A>(data, ws, true).map(|(lml, _)| lml)
    }

    /// `ln p(y)`, *adding* its gradient (layout of [`Self::parameters`]) to
    /// `grad`, with the dense kernels of `A` (the bench's same-run baseline
    /// comparison; see [`crate::numerics::DenseAlgebra`]). Not a stable API.
    #[doc(hidden)]
    pub fn lml_gradient_with_algebra<A: DenseAlgebra>(
        &self,
        data: &Dataset,
        ws: &mut Workspace,
        grad: &mut [f64],
    ) -> Result<f64> {
        crate::error::check_len(grad.len(), self.n_parameters(), "gradient")?;
        self.lml_gradient_into::<A>(data, ws, grad)
    }

    /// `ln p(y)`; *adds* its gradient (layout of [`Self::parameters`]) to `grad`.
    pub(crate) fn lml_gradient_into<A: DenseAlgebra>(
        &self,
        data: &Dataset,
        ws: &mut Workspace,
        grad: &mut [f64],
    ) -> Result<f64> {
        let (lml, _) = self.factorise_mean::<A>(data, ws, true)?;
        let n = data.len();
        let d = self.dim();
        let nw = self.mean.n_weights();
        let var = self.kernel.signal_variance;
        let kind = self.kernel.kind;
        A::solve_upper_transposed(&ws.l, n, &mut ws.alpha[..n]);
        ws.tmp.resize(n * n, 0.0);
        ws.inv.resize(n * n, 0.0);
        A::inverse(&ws.l, n, &mut ws.tmp, &mut ws.inv);
        let alpha = &ws.alpha[..n];
        // Mean weights: X^T a.
        let inputs = data.inputs();
        for (i, &a) in alpha.iter().enumerate() {
            for (g, x) in grad[..nw].iter_mut().zip(inputs.row(i)) {
                *g += x * a;
            }
        }
        let (g_len, rest) = grad[nw..].split_at_mut(d);
        // Dimension-major scaled inputs, so each row's length-scale sums are
        // contiguous.
        ws.soa.resize(n * d, 0.0);
        for (j, x) in ws.scaled.chunks_exact(d).enumerate() {
            for (k, v) in x.iter().enumerate() {
                ws.soa[k * n + j] = *v;
            }
        }
        ws.row.resize(n, 0.0);
        let mut g_var = 0.0;
        let mut g_noise = 0.0;
        for i in 0..n {
            let w_ii = alpha[i] * alpha[i] - ws.inv[i * n + i];
            g_var += w_ii * ws.k[i * n + i];
            g_noise += w_ii * self.noise.variance_at(data.scale_at(i));
            let span = i * n + i + 1..(i + 1) * n;
            // Off-diagonal terms appear twice in the trace.
            g_var += 2.0
                * gradient_row(GradientRow {
                    kind,
                    var,
                    alpha_i: alpha[i],
                    alpha: &alpha[i + 1..],
                    inv: &ws.inv[span.clone()],
                    k: &ws.k[span.clone()],
                    r2: &ws.r2[span],
                    soa: &ws.soa,
                    n,
                    first: i + 1,
                    x: &ws.scaled[i * d..(i + 1) * d],
                    buf: &mut ws.row[i + 1..],
                    g_len,
                });
        }
        rest[0] += 0.5 * g_var;
        rest[1] += 0.5 * g_noise;
        Ok(lml)
    }

    /// Conditions the model on `data` (batch, `O(n^3)`).
    pub fn condition(&self, data: &Dataset) -> Result<crate::posterior::Posterior> {
        crate::posterior::Posterior::new(self.clone(), data)
    }
}

/// The inputs of one row `i` of the gradient's pair sum (pairs `j > i`).
struct GradientRow<'a> {
    kind: KernelKind,
    var: f64,
    alpha_i: f64,
    alpha: &'a [f64],
    inv: &'a [f64],
    k: &'a [f64],
    r2: &'a [f64],
    soa: &'a [f64],
    n: usize,
    first: usize,
    x: &'a [f64],
    buf: &'a mut [f64],
    g_len: &'a mut [f64],
}

crate::numerics::simd_dispatch!(
    /// Adds row `i`'s pairs to the length-scale gradient and returns
    /// `sum_j W_ij K_ij` (for the signal-variance gradient), where
    /// `W = a a^T - Sigma^{-1}`.
    fn gradient_row(r: GradientRow<'_>) -> f64 => gradient_row_impl
);

#[inline(always)]
fn gradient_row_impl(r: GradientRow<'_>) -> f64 {
    let m = r.alpha.len();
    let buf = &mut r.buf[..m];
    for ((b, a), v) in buf.iter_mut().zip(r.alpha).zip(r.inv) {
        *b = r.alpha_i * a - v;
    }
    let g_var = crate::numerics::dot(buf, &r.k[..m]);
    // buf_j <- W_ij * dK_ij / d ln l_d divided by the squared coordinate gap:
    // var * h(r), h = -g'(r)/r computed from g = K_ij / var without a new exp.
    let (k, r2) = (&r.k[..m], &r.r2[..m]);
    match r.kind {
        KernelKind::Rbf => {
            for (b, kij) in buf.iter_mut().zip(k) {
                *b *= kij;
            }
        }
        KernelKind::Matern12 => {
            for ((b, kij), d2) in buf.iter_mut().zip(k).zip(r2) {
                let rr = d2.sqrt();
                *b *= if rr > 0.0 { kij / rr } else { 0.0 };
            }
        }
        KernelKind::Matern32 => {
            for ((b, kij), d2) in buf.iter_mut().zip(k).zip(r2) {
                let s = SQRT_3 * d2.sqrt();
                *b *= 3.0 * kij / (1.0 + s);
            }
        }
        KernelKind::Matern52 => {
            for ((b, kij), d2) in buf.iter_mut().zip(k).zip(r2) {
                let s = SQRT_5 * d2.sqrt();
                *b *= (5.0 / 3.0) * (1.0 + s) * kij / (1.0 + s + s * s / 3.0);
            }
        }
    }
    for (dd, (g, &xd)) in r.g_len.iter_mut().zip(r.x).enumerate() {
        let coords = &r.soa[dd * r.n + r.first..dd * r.n + r.first + m];
        let mut acc = [0.0f64; 4];
        let mut cb = buf.chunks_exact(4);
        let mut cc = coords.chunks_exact(4);
        for (bc, xc) in (&mut cb).zip(&mut cc) {
            for l in 0..4 {
                let t = xd - xc[l];
                acc[l] += bc[l] * (t * t);
            }
        }
        let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
        for (b, c) in cb.remainder().iter().zip(cc.remainder()) {
            let t = xd - c;
            s += b * (t * t);
        }
        *g += s;
    }
    let _ = r.var;
    g_var
}
