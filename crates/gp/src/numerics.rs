//! Dense linear algebra on small row-major buffers, the jitter policy, and
//! log-sum-exp helpers for mixture weights (Eq. 45, 50, 53).
//!
//! All matrices here are square, `n x n`, row-major, and only their lower
//! triangle is read or written. They are plain `&[f64]` slices so callers can
//! keep the storage in a reusable workspace (no allocation per evaluation).

use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result};

/// `ln(2 pi)`, the constant of the Gaussian log density (Eq. 1 and Eq. 42).
pub const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Relative diagonal jitter added to every training covariance by default.
pub const DEFAULT_JITTER: f64 = 1e-10;

/// Largest relative jitter the batch Cholesky escalates to before failing.
pub const DEFAULT_MAX_JITTER: f64 = 1e-6;

/// How the diagonal of a training covariance is regularised.
///
/// The policy, in full:
/// 1. Every training covariance gets `base * signal_variance` added to its
///    diagonal, always, in batch and online code alike. It is treated as part
///    of the kernel (so it is in the gradient of the signal variance), which
///    keeps online and batch conditioning identical. With the default
///    (`1e-10`) this is far below any physical noise but makes duplicate
///    inputs with zero noise factorisable.
/// 2. If a batch Cholesky still fails (a pivot not strictly positive or not
///    finite), the jitter is multiplied by `growth` and the factorisation
///    retried, up to `max * signal_variance`. The jitter actually used is
///    reported (see [`crate::Posterior::jitter`]). Beyond that the result is
///    [`GpError::NotPositiveDefinite`].
/// 3. The online model cannot re-factorise its past, so it only applies the
///    base jitter: an appended pivot that is not strictly positive is an
///    error and leaves the model unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JitterPolicy {
    /// Relative jitter always on the diagonal (multiplies the signal variance).
    pub base: f64,
    /// Largest relative jitter the batch factorisation may escalate to.
    pub max: f64,
    /// Factor between successive jitter attempts (> 1).
    pub growth: f64,
}

impl Default for JitterPolicy {
    fn default() -> Self {
        Self {
            base: DEFAULT_JITTER,
            max: DEFAULT_MAX_JITTER,
            growth: 10.0,
        }
    }
}

impl JitterPolicy {
    /// No jitter at all and no escalation (exact arithmetic; for tests).
    pub fn none() -> Self {
        Self {
            base: 0.0,
            max: 0.0,
            growth: 10.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let ok = self.base.is_finite()
            && self.max.is_finite()
            && self.growth.is_finite()
            && self.base >= 0.0
            && self.max >= self.base
            && self.growth > 1.0;
        if ok {
            Ok(())
        } else {
            Err(GpError::InvalidParameter {
                what: "jitter policy",
                reason: format!("need 0 <= base <= max and growth > 1, got {self:?}"),
            })
        }
    }
}

/// In-place Cholesky factorisation `A = L L^T` of the lower triangle of the
/// row-major `n x n` matrix `a`. On success the lower triangle holds `L`
/// (the strict upper triangle is left untouched). Returns `false` if a pivot
/// is not strictly positive and finite; `a` is then partly overwritten.
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    debug_assert!(a.len() >= n * n);
    for i in 0..n {
        let (done, rest) = a.split_at_mut(i * n);
        let row_i = &mut rest[..n];
        for j in 0..i {
            let row_j = &done[j * n..j * n + j + 1];
            let s = dot(&row_i[..j], &row_j[..j]);
            row_i[j] = (row_i[j] - s) / row_j[j];
        }
        let d = row_i[i] - dot(&row_i[..i], &row_i[..i]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        row_i[i] = d.sqrt();
    }
    true
}

/// Factorises `k + jitter * I` following `policy`, copying `k` into `l`.
/// `scale` is the signal variance the relative jitter multiplies. The base
/// jitter must already be on the diagonal of `k`. Returns the extra absolute
/// jitter that had to be added (0 when the first attempt succeeded).
pub(crate) fn cholesky_with_policy(
    k: &[f64],
    l: &mut [f64],
    n: usize,
    scale: f64,
    policy: &JitterPolicy,
) -> Result<f64> {
    let mut extra = 0.0;
    let mut relative = policy.base.max(f64::EPSILON);
    loop {
        l[..n * n].copy_from_slice(&k[..n * n]);
        if extra > 0.0 {
            for i in 0..n {
                l[i * n + i] += extra;
            }
        }
        if cholesky_in_place(l, n) {
            return Ok(extra);
        }
        relative *= policy.growth;
        if relative > policy.max * (1.0 + 1e-12) {
            return Err(GpError::NotPositiveDefinite {
                jitter: policy.base * scale + extra,
            });
        }
        extra = relative * scale;
    }
}

/// Solves `L x = b` in place (`b` becomes `x`), `L` row-major lower `n x n`.
pub fn solve_lower_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let row = &l[i * n..i * n + i + 1];
        let s = dot(&row[..i], &b[..i]);
        b[i] = (b[i] - s) / row[i];
    }
}

/// Solves `L^T x = b` in place (`b` becomes `x`), `L` row-major lower `n x n`.
pub fn solve_upper_transposed_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        b[i] /= l[i * n + i];
        let bi = b[i];
        let row = &l[i * n..i * n + i];
        for (bj, lij) in b[..i].iter_mut().zip(row) {
            *bj -= lij * bi;
        }
    }
}

/// Writes `(L L^T)^{-1}` (full, symmetric) into `out`, using `tmp` (`n x n`)
/// for `L^{-1}`. Cost about `n^3 / 3` multiply-adds.
pub fn inverse_from_cholesky(l: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
    // Rows of M = L^{-1}: M_i = (e_i - sum_{k<i} L_ik M_k) / L_ii.
    for i in 0..n {
        let (done, rest) = tmp.split_at_mut(i * n);
        let row = &mut rest[..n];
        row[..=i].fill(0.0);
        row[i] = 1.0;
        for k in 0..i {
            let lik = l[i * n + k];
            if lik != 0.0 {
                axpy(-lik, &done[k * n..k * n + k + 1], &mut row[..=k]);
            }
        }
        let inv = 1.0 / l[i * n + i];
        row[..=i].iter_mut().for_each(|v| *v *= inv);
    }
    // K^{-1} = M^T M: accumulate rank-one updates row by row of M.
    out[..n * n].fill(0.0);
    for k in 0..n {
        let mk = &tmp[k * n..k * n + k + 1];
        for i in 0..=k {
            let mki = mk[i];
            if mki != 0.0 {
                axpy(mki, &mk[..=i], &mut out[i * n..i * n + i + 1]);
            }
        }
    }
    for i in 0..n {
        for j in 0..i {
            out[j * n + i] = out[i * n + j];
        }
    }
}

/// Sum of `ln L_ii`, i.e. half the log determinant of `L L^T`.
pub fn half_log_det(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum()
}

/// Dot product of two equal-length slices.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four accumulators let the compiler vectorise without reassociating.
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for k in 0..4 {
            acc[k] += a[4 * c + k] * b[4 * c + k];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..n {
        s += a[i] * b[i];
    }
    s
}

/// `y += alpha * x` over equal-length slices.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `ln(sum_i exp(x_i))`, stable for large magnitudes. Returns `-inf` for an
/// empty slice or when every term is `-inf`; errors on NaN or `+inf`.
pub fn log_sum_exp(x: &[f64]) -> Result<f64> {
    if x.iter().any(|v| v.is_nan() || *v == f64::INFINITY) {
        return Err(GpError::NonFinite {
            what: "log-sum-exp terms",
        });
    }
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return Ok(f64::NEG_INFINITY);
    }
    Ok(max + x.iter().map(|v| (v - max).exp()).sum::<f64>().ln())
}

/// Turns log weights (e.g. `ln n_j + ln p(x | theta_j)`, Eq. 53) into
/// probabilities in place and returns the log normaliser `ln Z`. Errors if
/// the slice is empty, holds NaN or `+inf`, or every weight is `-inf`.
pub fn normalize_log_weights(log_w: &mut [f64]) -> Result<f64> {
    if log_w.is_empty() {
        return Err(GpError::Empty {
            what: "log weights",
        });
    }
    let z = log_sum_exp(log_w)?;
    if z == f64::NEG_INFINITY {
        return Err(GpError::InvalidParameter {
            what: "log weights",
            reason: "every weight is zero".into(),
        });
    }
    for v in log_w.iter_mut() {
        *v = (*v - z).exp();
    }
    Ok(z)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize) -> Vec<f64> {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] =
                    1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { n as f64 } else { 0.0 };
            }
        }
        a
    }

    #[test]
    fn cholesky_solves_and_inverts() {
        let n = 7;
        let a = spd(n);
        let mut l = a.clone();
        assert!(cholesky_in_place(&mut l, n));
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 2.0).collect();
        let mut x = b.clone();
        solve_lower_in_place(&l, n, &mut x);
        solve_upper_transposed_in_place(&l, n, &mut x);
        for i in 0..n {
            let ax: f64 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
            assert!((ax - b[i]).abs() < 1e-12);
        }
        let mut tmp = vec![0.0; n * n];
        let mut inv = vec![0.0; n * n];
        inverse_from_cholesky(&l, n, &mut tmp, &mut inv);
        for i in 0..n {
            for j in 0..n {
                let e: f64 = (0..n).map(|k| a[i * n + k] * inv[k * n + j]).sum();
                assert!((e - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn singular_matrix_escalates_jitter_then_fails_cleanly() {
        let n = 3;
        let k = vec![1.0; n * n]; // rank one
        let mut l = vec![0.0; n * n];
        let extra = cholesky_with_policy(&k, &mut l, n, 1.0, &JitterPolicy::default()).unwrap();
        assert!(extra > 0.0 && extra <= DEFAULT_MAX_JITTER);
        let bad = vec![-1.0; n * n];
        assert!(matches!(
            cholesky_with_policy(&bad, &mut l, n, 1.0, &JitterPolicy::default()),
            Err(GpError::NotPositiveDefinite { .. })
        ));
        let nan = vec![f64::NAN; n * n];
        assert!(cholesky_with_policy(&nan, &mut l, n, 1.0, &JitterPolicy::default()).is_err());
    }

    #[test]
    fn log_sum_exp_is_stable() {
        let v = log_sum_exp(&[1000.0, 1000.0]).unwrap();
        assert!((v - (1000.0 + 2f64.ln())).abs() < 1e-12);
        let v = log_sum_exp(&[-1e4, -1e4 - 2f64.ln()]).unwrap();
        assert!((v - (-1e4 + 1.5f64.ln())).abs() < 1e-9);
        assert_eq!(log_sum_exp(&[]).unwrap(), f64::NEG_INFINITY);
        assert!(log_sum_exp(&[0.0, f64::NAN]).is_err());
        let mut w = [-2000.0, -2000.0 + 3f64.ln(), f64::NEG_INFINITY];
        normalize_log_weights(&mut w).unwrap();
        assert!((w[0] - 0.25).abs() < 1e-12 && (w[1] - 0.75).abs() < 1e-12 && w[2] == 0.0);
        assert!(normalize_log_weights(&mut [f64::NEG_INFINITY]).is_err());
    }
}
