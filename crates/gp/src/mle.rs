//! Bounded maximum-likelihood fitting (Eq. 41-43) with L-BFGS-B (from the
//! `ganesh` crate), random restarts and a seed.
//!
//! The free parameters are those of [`GpModel::parameters`]: the linear mean
//! weights (if the mean has them), `ln l_d`, `ln alpha_0` and `ln sigma_n^2`,
//! each box-bounded. The objective is the negative log marginal likelihood
//! summed over independent data sets (one output; fit outputs separately,
//! Eq. 42 sums over them), divided by the total number of points so the
//! tolerances do not depend on the data size.
//!
//! Starts: the first is the given model (clamped into the bounds); each
//! restart draws `ln l_d`, `ln alpha_0`, `ln sigma_n^2` uniformly from the
//! central half of their log bounds (e.g. length scales in `[0.1, 10]` for
//! bounds `[0.01, 100]`), from a ChaCha8 stream seeded by [`MleConfig::seed`]. Every
//! start's weights are initialised by GLS (Eq. 47) under its kernel. The best
//! point seen over all starts wins, even from a start whose optimiser stopped
//! on an error.

use std::cell::RefCell;
use std::convert::Infallible;

use ganesh::Vector;
use ganesh::algorithms::gradient::{
    LBFGSB, LBFGSBConfig, LBFGSBErrorMode, LBFGSBFTerminator, LBFGSBInfNormGTerminator,
};
use ganesh::core::{Callbacks, MaxSteps};
use ganesh::traits::{Algorithm, CostFunction, Gradient};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::error::{GpError, Result};
use crate::gls::gls_weights_with;
use crate::likelihood::{GpModel, Workspace};
use crate::numerics::Nalgebra;

/// How to fit. Bounds are in natural units (not logs); all `(lower, upper)`
/// with `0 < lower < upper` except the weights, which may be infinite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MleConfig {
    /// Bounds of every length scale.
    pub length_scale_bounds: (f64, f64),
    /// Bounds of the signal variance.
    pub signal_variance_bounds: (f64, f64),
    /// Bounds of the noise variance. The lower bound is what keeps
    /// near-noise-free data well conditioned.
    pub noise_variance_bounds: (f64, f64),
    /// Bounds of every mean weight.
    pub weight_bounds: (f64, f64),
    /// Random restarts in addition to the start from the given model.
    pub restarts: usize,
    /// Seed of the restart stream.
    pub seed: u64,
    /// Iteration limit per start.
    pub max_iterations: usize,
    /// A start stops when the largest projected-gradient component of the
    /// objective (negative log likelihood per point) falls below this.
    pub gradient_tolerance: f64,
    /// A start stops when one iteration changes the objective (negative log
    /// likelihood per point) by less than this.
    pub objective_tolerance: f64,
}

impl Default for MleConfig {
    fn default() -> Self {
        Self {
            length_scale_bounds: (1e-2, 1e2),
            signal_variance_bounds: (1e-4, 1e2),
            noise_variance_bounds: (1e-6, 1e1),
            weight_bounds: (f64::NEG_INFINITY, f64::INFINITY),
            restarts: 2,
            seed: 0,
            max_iterations: 200,
            gradient_tolerance: 1e-4,
            objective_tolerance: 1e-9,
        }
    }
}

impl MleConfig {
    fn validate(&self) -> Result<()> {
        for (what, (lo, hi)) in [
            ("length scale bounds", self.length_scale_bounds),
            ("signal variance bounds", self.signal_variance_bounds),
            ("noise variance bounds", self.noise_variance_bounds),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
                return Err(GpError::InvalidParameter {
                    what,
                    reason: format!("need finite 0 < lower < upper, got ({lo}, {hi})"),
                });
            }
        }
        let (lo, hi) = self.weight_bounds;
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(GpError::InvalidParameter {
                what: "weight bounds",
                reason: format!("need lower < upper, got ({lo}, {hi})"),
            });
        }
        for (what, v) in [
            ("gradient tolerance", self.gradient_tolerance),
            ("objective tolerance", self.objective_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GpError::InvalidParameter {
                    what,
                    reason: format!("must be finite and > 0, got {v}"),
                });
            }
        }
        if self.max_iterations == 0 {
            return Err(GpError::Empty {
                what: "iteration limit",
            });
        }
        Ok(())
    }

    /// Bounds on the flat parameter vector of a model with `nw` weights and `d` dimensions.
    fn flat_bounds(&self, nw: usize, d: usize) -> Vec<(f64, f64)> {
        let ln = |(a, b): (f64, f64)| (a.ln(), b.ln());
        let mut v = vec![self.weight_bounds; nw];
        v.extend(std::iter::repeat_n(ln(self.length_scale_bounds), d));
        v.push(ln(self.signal_variance_bounds));
        v.push(ln(self.noise_variance_bounds));
        v
    }
}

/// The result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct MleFit {
    /// The model at the best parameters found.
    pub model: GpModel,
    /// Its log marginal likelihood, summed over the data sets.
    pub log_marginal_likelihood: f64,
    /// Objective evaluations (each with its gradient) over all starts.
    pub evaluations: usize,
    /// Starts whose optimiser ran to completion without error.
    pub starts_completed: usize,
}

struct Objective<'a> {
    template: GpModel,
    data: &'a [Dataset],
    scale: f64,
    state: RefCell<State>,
}

#[derive(Default)]
struct State {
    ws: Workspace,
    model: Option<GpModel>,
    last_x: Vec<f64>,
    last: Option<(f64, Vec<f64>)>,
    best: Option<(f64, Vec<f64>)>,
    evaluations: usize,
    error: Option<GpError>,
}

impl Objective<'_> {
    /// Negative mean log likelihood and its gradient at `x`, cached.
    fn eval(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let mut st = self.state.borrow_mut();
        if let Some(v) = &st.last
            && st.last_x == x
        {
            return v.clone();
        }
        let st = &mut *st;
        st.evaluations += 1;
        let model = st.model.get_or_insert_with(|| self.template.clone());
        let mut grad = vec![0.0; x.len()];
        let result = model.set_parameters(x).and_then(|()| {
            let mut total = 0.0;
            for set in self.data {
                total += model.lml_gradient_into::<Nalgebra>(set, &mut st.ws, &mut grad)?;
            }
            Ok(total)
        });
        let out = match result {
            Ok(lml) if lml.is_finite() && grad.iter().all(|g| g.is_finite()) => {
                let f = -lml * self.scale;
                grad.iter_mut().for_each(|g| *g *= -self.scale);
                if st.best.as_ref().is_none_or(|(b, _)| f < *b) {
                    st.best = Some((f, x.to_vec()));
                }
                (f, grad)
            }
            Ok(_) => {
                st.error.get_or_insert(GpError::NonFinite {
                    what: "log marginal likelihood",
                });
                (f64::INFINITY, vec![0.0; x.len()])
            }
            Err(e) => {
                st.error.get_or_insert(e);
                (f64::INFINITY, vec![0.0; x.len()])
            }
        };
        st.last_x.clear();
        st.last_x.extend_from_slice(x);
        st.last = Some(out.clone());
        out
    }
}

impl CostFunction for Objective<'_> {
    fn evaluate(&self, x: &Vector, _: &()) -> std::result::Result<f64, Infallible> {
        Ok(self.eval(&x.to_vec()).0)
    }
}

impl Gradient for Objective<'_> {
    fn gradient(&self, x: &Vector, _: &()) -> std::result::Result<Vector, Infallible> {
        Ok(Vector::from_vec(self.eval(&x.to_vec()).1))
    }

    fn evaluate_with_gradient(
        &self,
        x: &Vector,
        _: &(),
    ) -> std::result::Result<(f64, Vector), Infallible> {
        let (f, g) = self.eval(&x.to_vec());
        Ok((f, Vector::from_vec(g)))
    }
}

/// Fits `initial`'s parameters to `data` (independent data sets of one
/// output) by bounded maximum likelihood. The kernel family, mean structure
/// (which parts exist) and jitter policy of `initial` are kept.
pub fn fit_mle(initial: &GpModel, data: &[Dataset], config: &MleConfig) -> Result<MleFit> {
    config.validate()?;
    initial.validate()?;
    if data.is_empty() {
        return Err(GpError::Empty { what: "data sets" });
    }
    let total: usize = data.iter().map(Dataset::len).sum();
    let nw = initial.mean.n_weights();
    let d = initial.dim();
    let bounds = config.flat_bounds(nw, d);
    let objective = Objective {
        template: initial.clone(),
        data,
        scale: 1.0 / total as f64,
        state: RefCell::new(State::default()),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut completed = 0;
    let mut gls_ws = Workspace::new();
    for start in 0..=config.restarts {
        let mut x0 = initial.parameters();
        if start > 0 {
            // The central half of each log interval: at the extremes of the
            // box the likelihood is flattest and starts converge slowest.
            for (v, &(lo, hi)) in x0[nw..].iter_mut().zip(&bounds[nw..]) {
                let q = 0.25 * (hi - lo);
                *v = rng.random_range(lo + q..hi - q);
            }
        }
        for (v, &(lo, hi)) in x0.iter_mut().zip(&bounds) {
            *v = v.clamp(lo, hi);
        }
        if nw > 0 {
            let mut m = initial.clone();
            if m.set_parameters(&x0).is_ok()
                && let Ok(w) = gls_weights_with(&m, data, &mut gls_ws)
                && w.iter().all(|v| v.is_finite())
            {
                for (v, (wi, &(lo, hi))) in x0[..nw].iter_mut().zip(w.iter().zip(&bounds)) {
                    *v = wi.clamp(lo, hi);
                }
            }
        }
        let lbfgsb_config = LBFGSBConfig::<f64>::default()
            .with_bounds(bounds.iter().copied())
            .map_err(|e| GpError::Optimisation(e.to_string()))?
            .with_error_mode(LBFGSBErrorMode::Skip);
        let optimisation = |e: ganesh::error::GaneshError| GpError::Optimisation(e.to_string());
        let callbacks = Callbacks::empty()
            .with_terminator(
                LBFGSBFTerminator::new(config.objective_tolerance).map_err(optimisation)?,
            )
            .with_terminator(
                LBFGSBInfNormGTerminator::new(config.gradient_tolerance).map_err(optimisation)?,
            )
            .with_terminator(MaxSteps(config.max_iterations));
        objective.state.borrow_mut().error = None;
        let result = LBFGSB::<f64>::default().process(
            &objective,
            &(),
            Vector::from_vec(x0),
            lbfgsb_config,
            callbacks,
        );
        if result.is_ok() && objective.state.borrow().error.is_none() {
            completed += 1;
        }
    }
    let st = objective.state.into_inner();
    let (f, x) = st.best.ok_or_else(|| {
        GpError::Optimisation(match st.error {
            Some(e) => format!("no start produced a finite likelihood: {e}"),
            None => "no start produced a finite likelihood".into(),
        })
    })?;
    let mut model = initial.clone();
    model.set_parameters(&x)?;
    Ok(MleFit {
        model,
        log_marginal_likelihood: -f / objective.scale,
        evaluations: st.evaluations,
        starts_completed: completed,
    })
}
