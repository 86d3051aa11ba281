//! Dense linear algebra on row-major buffers, the jitter policy, and
//! log-sum-exp helpers for mixture weights (Eq. 45, 50, 53).
//!
//! The Cholesky factorisation, the triangular solves and the inverse from
//! the factor are nalgebra's ([`nalgebra::Cholesky`],
//! `solve_lower_triangular_unchecked_mut`, `tr_solve_lower_triangular_unchecked_mut`,
//! `dot`), run on the caller's buffers (issue 10, item 5). Hand-written here
//! are only the vector helpers [`dot`] (fixed summation order; the online
//! model uses it, and its results are bit for bit what they were), [`axpy`]
//! and [`exp`]. `cargo run --release -p gp --example bench` times the
//! hand-written kernels this module had before against these, in the same
//! run; none was 2x faster on the sizes that matter (16 to 512), so none was
//! kept (the figures: `docs/measurements.md`).
//!
//! All matrices here are square, `n x n`, row-major, plain `&[f64]` slices
//! (so callers keep the storage in a reusable workspace: no allocation per
//! evaluation). Symmetric inputs are read from their **upper** triangle, and a
//! Cholesky factor `A = L L^T` is stored as `U = L^T` in the upper triangle.
//! That is `L` in column-major order, nalgebra's layout: the buffers are
//! nalgebra matrices and views without any copy or transposition.

use nalgebra::{Cholesky, DMatrix, DMatrixView, DMatrixViewMut, DVectorViewMut, Dyn, VecStorage};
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

/// Defines a public function that runs `$imp` compiled for AVX2 when the CPU
/// has it, and the portable build otherwise. The bodies use plain `a * b + c`
/// (no fused multiply-add) and a fixed summation order, so both paths give
/// bit-identical results: only the vector width differs.
macro_rules! simd_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),*) $(-> $ret:ty)? => $imp:path) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn wide($($arg: $ty),*) $(-> $ret)? {
                    $imp($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    return unsafe { wide($($arg),*) };
                }
            }
            $imp($($arg),*)
        }
    };
}
pub(crate) use simd_dispatch;

/// The factor `L` (lower, column-major) of a row-major buffer holding `U = L^T`
/// in its upper triangle, as an nalgebra view (no copy).
fn lower_view(u: &[f64], n: usize) -> DMatrixView<'_, f64> {
    DMatrixView::from_slice(&u[..n * n], n, n)
}

/// True if every diagonal entry of the factor is strictly positive and finite.
fn pivots_ok(l: &DMatrix<f64>) -> bool {
    (0..l.nrows()).all(|i| {
        let d = l[(i, i)];
        d > 0.0 && d.is_finite()
    })
}

/// [`nalgebra::Cholesky`] of the `n x n` buffer `a` (`a.len() == n * n`), in
/// place and without allocating: the buffer is moved into an owned
/// `DMatrix`, factorised, and moved back. Same layout and contract as
/// [`cholesky_in_place`].
pub(crate) fn cholesky_buffer(a: &mut Vec<f64>, n: usize) -> bool {
    debug_assert_eq!(a.len(), n * n);
    // Wrapping the storage moves the buffer: no copy, no allocation.
    let m = DMatrix::from_data(VecStorage::new(Dyn(n), Dyn(n), std::mem::take(a)));
    // `new_unchecked` gives the matrix back even when a pivot fails (`new`
    // would drop it, and the buffer with it); a failed pivot leaves a zero,
    // negative-root NaN or infinite diagonal entry, checked below. Otherwise
    // it is the same arithmetic as `Cholesky::new`.
    let l = Cholesky::new_unchecked(m).unpack_dirty();
    let ok = pivots_ok(&l);
    *a = l.data.into();
    ok
}

/// In-place Cholesky factorisation `A = L L^T = U^T U` of the symmetric
/// row-major `n x n` matrix `a`, read from its upper triangle. On success
/// the upper triangle holds `U = L^T` (the strict lower triangle is left
/// untouched). Returns `false` if a pivot is not strictly positive and
/// finite; `a` is then partly overwritten.
///
/// This is [`nalgebra::Cholesky`] (the row-major upper triangle is the
/// column-major lower triangle nalgebra reads). nalgebra factorises an owned
/// matrix, so this copies `a` into one (one allocation); the crate's own
/// paths factorise their workspace buffers in place without allocating.
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    let a = &mut a[..n * n];
    let mut m = a.to_vec();
    let ok = cholesky_buffer(&mut m, n);
    a.copy_from_slice(&m);
    ok
}

/// Solves `L x = b` in place (`b` becomes `x`), with `L^T` stored in the
/// upper triangle of `u` as returned by [`cholesky_in_place`]. nalgebra's
/// forward substitution on a view of `u`; no allocation.
pub fn solve_lower_in_place(u: &[f64], n: usize, b: &mut [f64]) {
    let mut x = DVectorViewMut::from_slice(&mut b[..n], n);
    lower_view(u, n).solve_lower_triangular_unchecked_mut(&mut x);
}

/// Solves `L^T x = b` in place (`b` becomes `x`), with `L^T` stored in the
/// upper triangle of `u` as returned by [`cholesky_in_place`]. nalgebra's
/// back substitution on a view of `u`; no allocation.
pub fn solve_upper_transposed_in_place(u: &[f64], n: usize, b: &mut [f64]) {
    let mut x = DVectorViewMut::from_slice(&mut b[..n], n);
    lower_view(u, n).tr_solve_lower_triangular_unchecked_mut(&mut x);
}

/// Writes `(L L^T)^{-1}` (full, symmetric) into `out` (`n x n`), using
/// `tmp` (`n x n`) for `M = L^{-1}`; `u` as returned by
/// [`cholesky_in_place`]. No allocation. nalgebra's triangular solve and
/// dot product, exploiting the triangular structure (about `n^3 / 3`
/// multiply-adds): column `j` of `M` is zero above row `j`, so only the
/// trailing block `L[j.., j..] m = e_1` is solved; then
/// `(M^T M)_ij = M[j.., i] . M[j.., j]` for `i <= j`. (nalgebra's
/// `Cholesky::inverse` solves `L L^T X = I` with dense right-hand sides:
/// three times the work, and about three times the time in the bench.)
pub fn inverse_from_cholesky(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
    let l = lower_view(u, n);
    let mut m = DMatrixViewMut::from_slice(&mut tmp[..n * n], n, n);
    m.fill(0.0);
    for j in 0..n {
        m[(j, j)] = 1.0;
        l.view((j, j), (n - j, n - j))
            .solve_lower_triangular_unchecked_mut(&mut m.view_mut((j, j), (n - j, 1)));
    }
    let m = DMatrixView::from_slice(&tmp[..n * n], n, n);
    for j in 0..n {
        let mj = m.view((j, j), (n - j, 1));
        for i in 0..=j {
            let v = m.view((j, i), (n - j, 1)).dot(&mj);
            out[i * n + j] = v;
            out[j * n + i] = v;
        }
    }
}

/// The dense kernels of the batch paths (likelihood, gradient), as a type
/// parameter. The crate always uses [`Nalgebra`]; the trait exists so that
/// `examples/bench.rs` can run the very same end-to-end likelihood and
/// gradient code on its copy of the pre-nalgebra hand-written kernels, in
/// the same run (issue 10, item 5). Not a stable API.
#[doc(hidden)]
pub trait DenseAlgebra {
    /// [`cholesky_in_place`] on a buffer of exactly `n * n` entries, without
    /// allocating.
    fn cholesky(a: &mut Vec<f64>, n: usize) -> bool;
    /// [`solve_lower_in_place`].
    fn solve_lower(u: &[f64], n: usize, b: &mut [f64]);
    /// [`solve_upper_transposed_in_place`].
    fn solve_upper_transposed(u: &[f64], n: usize, b: &mut [f64]);
    /// [`inverse_from_cholesky`].
    fn inverse(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]);
}

/// The kernels of this module (nalgebra): what every path of the crate uses.
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct Nalgebra;

impl DenseAlgebra for Nalgebra {
    fn cholesky(a: &mut Vec<f64>, n: usize) -> bool {
        cholesky_buffer(a, n)
    }
    fn solve_lower(u: &[f64], n: usize, b: &mut [f64]) {
        solve_lower_in_place(u, n, b);
    }
    fn solve_upper_transposed(u: &[f64], n: usize, b: &mut [f64]) {
        solve_upper_transposed_in_place(u, n, b);
    }
    fn inverse(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
        inverse_from_cholesky(u, n, tmp, out);
    }
}

/// Factorises `k + jitter * I` following `policy`, copying `k` into `l`
/// (resized to `n * n`; no allocation once it has had that capacity).
/// `scale` is the signal variance the relative jitter multiplies. The base
/// jitter must already be on the diagonal of `k`. Returns the extra absolute
/// jitter that had to be added (0 when the first attempt succeeded).
pub(crate) fn cholesky_with_policy<A: DenseAlgebra>(
    k: &[f64],
    l: &mut Vec<f64>,
    n: usize,
    scale: f64,
    policy: &JitterPolicy,
) -> Result<f64> {
    let mut extra = 0.0;
    let mut relative = policy.base.max(f64::EPSILON);
    l.resize(n * n, 0.0);
    loop {
        l.copy_from_slice(&k[..n * n]);
        if extra > 0.0 {
            for i in 0..n {
                l[i * n + i] += extra;
            }
        }
        if A::cholesky(l, n) {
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

/// Sum of `ln L_ii`, i.e. half the log determinant of `L L^T`.
pub fn half_log_det(u: &[f64], n: usize) -> f64 {
    (0..n).map(|i| u[i * n + i].ln()).sum()
}

/// Dot product of two equal-length slices (fixed summation order).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four lanes of independent accumulators, in chunks of exactly four: one
    // vector operation per chunk, at most three scalar leftovers (the inner
    // loops here are short), and a summation order that does not depend on
    // the vector width.
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

/// `y += alpha * x` over equal-length slices.
#[inline(always)]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `exp(x)` with a relative error below `4e-16`, written so that loops over
/// it vectorise (no libm call): Cody-Waite reduction `x = k ln2 + r`,
/// a degree-12 Taylor polynomial on `|r| <= ln2 / 2`, and `2^k` assembled
/// from its bits. Arguments are clamped to `[-708, 709]` (so `exp` of a very
/// negative number is about `3e-308` instead of 0); NaN stays NaN.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // fdlibm ln2_hi
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // fdlibm ln2_lo
    // 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let x = x.clamp(-708.0, 709.0);
    let t = x * LOG2E + SHIFTER;
    let k = t - SHIFTER;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    let ki = t.to_bits().wrapping_sub(SHIFTER.to_bits()) as i64;
    let scale = f64::from_bits((ki + 1023).wrapping_shl(52) as u64);
    p * scale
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

/// `ln((1/L) sum_i exp(x_i))`: the log of an average of likelihoods given by
/// their logs, as in the Monte Carlo prior average of Eq. 44. Errors on an
/// empty slice, NaN or `+inf`.
pub fn log_mean_exp(x: &[f64]) -> Result<f64> {
    if x.is_empty() {
        return Err(GpError::Empty {
            what: "log-mean-exp terms",
        });
    }
    Ok(log_sum_exp(x)? - (x.len() as f64).ln())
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
        for n in [1, 7, 70] {
            let a = spd(n);
            let mut l = a.clone();
            assert!(cholesky_in_place(&mut l, n));
            for i in 0..n {
                for j in 0..i {
                    assert_eq!(l[i * n + j], a[i * n + j], "strict lower triangle kept");
                }
            }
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
                    assert_eq!(inv[i * n + j], inv[j * n + i]);
                }
            }
        }
    }

    #[test]
    fn cholesky_buffer_rejects_bad_pivots_and_keeps_its_storage() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let n = 3;
            let mut a = spd(n);
            a[2 * n + 2] = bad;
            let ptr = a.as_ptr();
            assert!(!cholesky_buffer(&mut a, n), "pivot {bad}");
            assert_eq!((a.as_ptr(), a.len()), (ptr, n * n));
            a.copy_from_slice(&spd(n));
            assert!(cholesky_buffer(&mut a, n));
            assert_eq!(a.as_ptr(), ptr);
        }
        assert!(cholesky_in_place(&mut [], 0));
    }

    #[test]
    fn singular_matrix_escalates_jitter_then_fails_cleanly() {
        let n = 3;
        let k = vec![1.0; n * n]; // rank one
        let mut l = vec![0.0; n * n];
        let extra =
            cholesky_with_policy::<Nalgebra>(&k, &mut l, n, 1.0, &JitterPolicy::default()).unwrap();
        assert!(extra > 0.0 && extra <= DEFAULT_MAX_JITTER);
        let bad = vec![-1.0; n * n];
        assert!(matches!(
            cholesky_with_policy::<Nalgebra>(&bad, &mut l, n, 1.0, &JitterPolicy::default()),
            Err(GpError::NotPositiveDefinite { .. })
        ));
        let nan = vec![f64::NAN; n * n];
        assert!(
            cholesky_with_policy::<Nalgebra>(&nan, &mut l, n, 1.0, &JitterPolicy::default())
                .is_err()
        );
    }

    #[test]
    fn vectorisable_exp_matches_std() {
        let mut worst: f64 = 0.0;
        for i in 0..200_001 {
            let x = -708.0 + 1417.0 * i as f64 / 200_000.0;
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 4e-16, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1e6) < 1e-300 && exp(-1e6) >= 0.0);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn log_sum_exp_is_stable() {
        let v = log_sum_exp(&[1000.0, 1000.0]).unwrap();
        assert!((v - (1000.0 + 2f64.ln())).abs() < 1e-12);
        let v = log_sum_exp(&[-1e4, -1e4 - 2f64.ln()]).unwrap();
        assert!((v - (-1e4 + 1.5f64.ln())).abs() < 1e-9);
        assert_eq!(log_sum_exp(&[]).unwrap(), f64::NEG_INFINITY);
        let v = log_mean_exp(&[-800.0, -800.0 + 3f64.ln()]).unwrap();
        assert!((v - (-800.0 + 2f64.ln())).abs() < 1e-12);
        assert!(log_mean_exp(&[]).is_err());
        assert!(log_sum_exp(&[0.0, f64::NAN]).is_err());
        let mut w = [-2000.0, -2000.0 + 3f64.ln(), f64::NEG_INFINITY];
        normalize_log_weights(&mut w).unwrap();
        assert!((w[0] - 0.25).abs() < 1e-12 && (w[1] - 0.75).abs() < 1e-12 && w[2] == 0.0);
        assert!(normalize_log_weights(&mut [f64::NEG_INFINITY]).is_err());
    }
}
