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
//! - [`numerics`]: Cholesky, triangular solves and inverse on nalgebra, with
//!   a documented [`JitterPolicy`], and log-sum-exp helpers for mixture
//!   weights (Eq. 45, 53).
//!
//! # Example
//!
//! ```
//! use gp::*;
//!
//! // Three candidate points in 2-D; a Matern 1/2 GP with a per-candidate
//! // prior mean (the RTE shape), conditioned online.
//! let candidates = Points::from_rows(&[[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])?;
//! let model = GpModel::new(
//!     Kernel::isotropic(KernelKind::Matern12, 2, 1.0, 4.0)?,
//!     MeanFunction::table(vec![0.5, 1.0, -1.0]),
//!     NoiseModel::new(0.01)?,
//! )?;
//! let mut online = OnlineGp::new(OnlineConfig::from_model(&model, 16), candidates)?;
//! online.observe(1, &[1.4])?;
//! assert!(online.mean(0)?[1] > 1.3 && online.variance()[1] < 0.02);
//! let lml = online.log_marginal_likelihood(0)?; // running, for mixture weights
//!
//! // The same thing in batch, and a maximum-likelihood fit.
//! let data = Dataset::new(online.candidates().select(&[1])?, vec![1.4])?
//!     .with_table_index(vec![1])?;
//! assert!((model.log_marginal_likelihood(&data)? - lml).abs() < 1e-12);
//! let fit = fit_mle(&model, &[data], &MleConfig { restarts: 1, seed: 7, ..MleConfig::default() })?;
//! assert!(fit.log_marginal_likelihood >= lml);
//! # Ok::<(), GpError>(())
//! ```
//!
//! # Numerics
//!
//! - Jitter: every training covariance carries `1e-10 * signal_variance` on
//!   its diagonal (treated as part of the kernel); batch factorisations
//!   escalate it tenfold up to `1e-6` before failing, the online model never
//!   escalates (see [`JitterPolicy`]). Duplicate inputs are well posed through
//!   the noise; near-zero noise through the jitter and the MLE noise bound.
//! - Kernel values below [`PROFILE_FLOOR`] (`1e-150`) are exactly 0, which
//!   keeps subnormal arithmetic out of the factorisations.
//! - `exp` is a polynomial implementation ([`numerics::exp`], relative error
//!   below `4e-16`) so kernel loops vectorise; the kernel, gradient and online
//!   loops are compiled twice and dispatched at run time to AVX2 when
//!   available. Neither path uses fused multiply-adds and summation orders
//!   are fixed, so both give the same bits.
//! - The batch dense algebra (Cholesky, triangular solves, inverse) is
//!   nalgebra's, on the workspace buffers (no allocation per evaluation; no
//!   fused multiply-adds either, so results do not depend on the CPU); the
//!   online model's packed, one-row-at-a-time factor is its own.
//! - Storage conventions: points are row-major; a Cholesky factor is kept as
//!   `U = L^T` in the upper triangle of a row-major buffer (see [`numerics`]).
//!
//! # Boundaries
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
pub use kernel::{Kernel, KernelKind, PROFILE_FLOOR};
pub use likelihood::{GpModel, LmlGradient, Workspace};
pub use mean::MeanFunction;
pub use mle::{MleConfig, MleFit, fit_mle};
pub use noise::NoiseModel;
pub use numerics::{JitterPolicy, log_mean_exp, log_sum_exp, normalize_log_weights};
pub use online::{OnlineConfig, OnlineGp};
pub use posterior::{Posterior, Prediction};
