//! Gaussian-process regression for colearn.
//!
//! Every model in colearn is a Gaussian process: the RTE baseline, each
//! cluster of the Dirichlet-process mixture, the Monte Carlo prior samples and
//! the likelihoods inside the Gibbs sampler. This crate provides them:
//!
//! - [`Kernel`]: RBF and Matern 1/2, 3/2, 5/2 with per-dimension length
//!   scales (Eq. 4-6) and a signal variance;
//! - [`MeanFunction`]: constant, per-point table, linear `X w` (Eq. 31);
//! - [`NoiseModel`]: one variance, optionally scaled per point (Eq. 2, 43);
//! - [`GpModel`]: log marginal likelihood (Eq. 42) with an analytic gradient,
//!   batch conditioning (Eq. 3) and an allocation-free path via [`Workspace`];
//! - [`fit_mle`]: bounded maximum likelihood (Eq. 41) with L-BFGS-B,
//!   restarts and a seed; [`gls_weights`]: Eq. 47;
//! - [`OnlineGp`]: `O(n^2 + P n)` conditioning on one more observation with
//!   the posterior over a fixed candidate set of `P` points kept current,
//!   plus the running log marginal likelihood;
//! - [`numerics`]: Cholesky with a documented [`JitterPolicy`], and
//!   log-sum-exp helpers for mixture weights (Eq. 45, 53).
//!
//! It knows nothing about robots, gaits, repertoires or files: inputs are
//! points in `R^D`, candidates are indices into a point set, targets are
//! numbers. Every failure (NaN input, singular covariance, full storage) is a
//! [`GpError`], never a NaN result or a panic. Every random process takes a
//! seed.

mod data;
mod error;
mod gls;
mod kernel;
mod likelihood;
mod mean;
mod mle;
mod noise;
pub mod numerics;
mod online;
mod posterior;

pub use data::{Dataset, Points};
pub use error::{GpError, Result};
pub use gls::{gls_weights, gls_weights_with};
pub use kernel::{Kernel, KernelKind};
pub use likelihood::{GpModel, LmlGradient, Workspace};
pub use mean::MeanFunction;
pub use mle::{MleConfig, MleFit, fit_mle};
pub use noise::NoiseModel;
pub use numerics::{JitterPolicy, log_mean_exp, log_sum_exp, normalize_log_weights};
pub use online::{OnlineConfig, OnlineGp};
pub use posterior::{Posterior, Prediction};
