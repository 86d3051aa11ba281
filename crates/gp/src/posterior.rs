//! Batch conditioning (Eq. 3): the reference the online model is tested against.

use crate::data::{Dataset, Points};
use crate::error::{Result, check_len};
use crate::kernel::{profile_in_place, sq_dist};
use crate::likelihood::{GpModel, Workspace};
use crate::numerics::{dot, solve_lower_in_place, solve_upper_transposed_in_place};

/// Posterior mean and latent variance (noise excluded) at a set of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Posterior mean, one per point.
    pub mean: Vec<f64>,
    /// Posterior variance of the latent function, one per point (>= 0).
    pub variance: Vec<f64>,
}

/// A model conditioned on one data set.
#[derive(Debug, Clone)]
pub struct Posterior {
    model: GpModel,
    n: usize,
    scaled: Vec<f64>,
    l: Vec<f64>,
    alpha: Vec<f64>,
    lml: f64,
    extra_jitter: f64,
}

impl Posterior {
    pub(crate) fn new(model: GpModel, data: &Dataset) -> Result<Self> {
        let mut ws = Workspace::new();
        let (lml, extra_jitter) = model.factorise(data, &mut ws)?;
        let n = data.len();
        solve_upper_transposed_in_place(&ws.l, n, &mut ws.alpha[..n]);
        Ok(Self {
            model,
            n,
            scaled: ws.scaled,
            l: ws.l,
            alpha: ws.alpha,
            lml,
            extra_jitter,
        })
    }

    /// The model this posterior was conditioned from.
    pub fn model(&self) -> &GpModel {
        &self.model
    }

    /// Number of training points.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (a data set has at least one point).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `ln p(y | theta)` of the training data.
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.lml
    }

    /// Diagonal jitter added beyond the policy's base (absolute; 0 normally).
    pub fn jitter(&self) -> f64 {
        self.extra_jitter
    }

    /// Predicts at `points`; `table_index` gives each point's mean-table
    /// index when the mean uses a table.
    pub fn predict(&self, points: &Points, table_index: Option<&[usize]>) -> Result<Prediction> {
        self.model.kernel.check_dim(points.dim())?;
        if let Some(t) = table_index {
            check_len(t.len(), points.len(), "table index")?;
        }
        let d = self.model.dim();
        let var = self.model.kernel.signal_variance;
        let kind = self.model.kernel.kind;
        let mut scaled = Vec::new();
        self.model
            .kernel
            .scale_points(points.as_slice(), &mut scaled);
        let mut kc = vec![0.0; self.n];
        let mut mean = Vec::with_capacity(points.len());
        let mut variance = Vec::with_capacity(points.len());
        for (p, xp) in scaled.chunks_exact(d).enumerate() {
            for (i, k) in kc.iter_mut().enumerate() {
                *k = sq_dist(&self.scaled[i * d..(i + 1) * d], xp);
            }
            profile_in_place(kind, var, &mut kc);
            let m = self
                .model
                .mean
                .value(points.row(p), table_index.map(|t| t[p]))?;
            mean.push(m + dot(&kc, &self.alpha[..self.n]));
            solve_lower_in_place(&self.l, self.n, &mut kc);
            variance.push((var - dot(&kc, &kc)).max(0.0));
        }
        Ok(Prediction { mean, variance })
    }
}
