//! Stationary kernels with per-dimension length scales (Eq. 4-6).
//!
//! `k(a, b) = signal_variance * g(r)`, with the anisotropic distance of Eq. 6,
//! `r^2 = sum_d (a_d - b_d)^2 / l_d^2`, and the profile `g`:
//!
//! | kind | `g(r)` | Eq. |
//! |---|---|---|
//! | RBF | `exp(-r^2 / 2)` | 4 |
//! | Matern 1/2 | `exp(-r)` | 5, nu = 1/2 |
//! | Matern 3/2 | `(1 + sqrt3 r) exp(-sqrt3 r)` | 5, nu = 3/2 |
//! | Matern 5/2 | `(1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r)` | 5, nu = 5/2 |

use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result, check_len, check_positive};
use crate::numerics::exp;

/// Kernel profile values below this are set to exactly 0. That is far below
/// any roundoff of a covariance (whose diagonal is >= the signal variance)
/// but keeps products of tiny correlations from becoming subnormal numbers,
/// whose arithmetic is about a hundred times slower.
pub const PROFILE_FLOOR: f64 = 1e-150;

/// `sqrt(2 nu)` of Eq. 5 for Matern 3/2.
pub(crate) const SQRT_3: f64 = 1.732_050_807_568_877_2;
/// `sqrt(2 nu)` of Eq. 5 for Matern 5/2.
pub(crate) const SQRT_5: f64 = 2.236_067_977_499_79;

/// The family of a stationary kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum KernelKind {
    /// Squared exponential, Eq. 4.
    Rbf,
    /// Matern with nu = 1/2 (exponential), Eq. 5. The RTE kernel.
    Matern12,
    /// Matern with nu = 3/2, Eq. 5. The kernel of the prior samples (Sec. V-D).
    Matern32,
    /// Matern with nu = 5/2, Eq. 5.
    Matern52,
}

impl KernelKind {
    /// All kinds, for tests and sweeps.
    pub const ALL: [KernelKind; 4] = [Self::Rbf, Self::Matern12, Self::Matern32, Self::Matern52];

    /// The profile `g` as a function of the squared scaled distance `r^2`.
    /// Values below [`PROFILE_FLOOR`] are returned as exactly 0.
    #[inline(always)]
    pub fn profile(self, r2: f64) -> f64 {
        let g = match self {
            Self::Rbf => exp(-0.5 * r2),
            Self::Matern12 => exp(-r2.sqrt()),
            Self::Matern32 => {
                let s = SQRT_3 * r2.sqrt();
                (1.0 + s) * exp(-s)
            }
            Self::Matern52 => {
                let s = SQRT_5 * r2.sqrt();
                (1.0 + s + s * s / 3.0) * exp(-s)
            }
        };
        if g < PROFILE_FLOOR { 0.0 } else { g }
    }

    /// `(g(r), h(r))` with `h = -g'(r) / r`, so that
    /// `d k / d ln l_d = signal_variance * h(r) * (a_d - b_d)^2 / l_d^2`.
    /// For Matern 1/2 `h` is singular at `r = 0`, where the product is 0; we
    /// return `h = 0` there.
    #[inline]
    pub fn profile_and_slope(self, r2: f64) -> (f64, f64) {
        match self {
            Self::Rbf => {
                let g = exp(-0.5 * r2);
                (g, g)
            }
            Self::Matern12 => {
                let r = r2.sqrt();
                let g = exp(-r);
                (g, if r > 0.0 { g / r } else { 0.0 })
            }
            Self::Matern32 => {
                let s = SQRT_3 * r2.sqrt();
                let e = exp(-s);
                ((1.0 + s) * e, 3.0 * e)
            }
            Self::Matern52 => {
                let s = SQRT_5 * r2.sqrt();
                let e = exp(-s);
                ((1.0 + s + s * s / 3.0) * e, (5.0 / 3.0) * (1.0 + s) * e)
            }
        }
    }
}

crate::numerics::simd_dispatch!(
    /// Replaces every squared scaled distance in `r2` by `scale * g(r2)`
    /// (vectorised; the same values as [`KernelKind::profile`]).
    pub(crate) fn profile_in_place(kind: KernelKind, scale: f64, r2: &mut [f64]) => profile_in_place_impl
);

#[inline(always)]
fn profile_in_place_impl(kind: KernelKind, scale: f64, r2: &mut [f64]) {
    // One loop per kind (so each vectorises); same arithmetic as `profile`.
    #[inline(always)]
    fn floor(g: f64) -> f64 {
        if g < PROFILE_FLOOR { 0.0 } else { g }
    }
    match kind {
        KernelKind::Rbf => r2
            .iter_mut()
            .for_each(|v| *v = scale * floor(exp(-0.5 * *v))),
        KernelKind::Matern12 => r2
            .iter_mut()
            .for_each(|v| *v = scale * floor(exp(-v.sqrt()))),
        KernelKind::Matern32 => r2.iter_mut().for_each(|v| {
            let s = SQRT_3 * v.sqrt();
            *v = scale * floor((1.0 + s) * exp(-s));
        }),
        KernelKind::Matern52 => r2.iter_mut().for_each(|v| {
            let s = SQRT_5 * v.sqrt();
            *v = scale * floor((1.0 + s + s * s / 3.0) * exp(-s));
        }),
    }
}

/// A stationary kernel: family, one length scale per input dimension, and a
/// signal (prior) variance `alpha_0` (Eq. 4-6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kernel {
    /// The family.
    pub kind: KernelKind,
    /// `l_d`, one per input dimension, each > 0.
    pub length_scales: Vec<f64>,
    /// `alpha_0`, the prior variance at any point, > 0.
    pub signal_variance: f64,
}

impl Kernel {
    /// A validated kernel.
    pub fn new(kind: KernelKind, length_scales: Vec<f64>, signal_variance: f64) -> Result<Self> {
        let k = Self {
            kind,
            length_scales,
            signal_variance,
        };
        k.validate()?;
        Ok(k)
    }

    /// A kernel with the same length scale in all `dim` dimensions.
    pub fn isotropic(
        kind: KernelKind,
        dim: usize,
        length_scale: f64,
        signal_variance: f64,
    ) -> Result<Self> {
        Self::new(kind, vec![length_scale; dim], signal_variance)
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.length_scales.len()
    }

    /// Checks every parameter is finite and positive.
    pub fn validate(&self) -> Result<()> {
        if self.length_scales.is_empty() {
            return Err(GpError::Empty {
                what: "length scales",
            });
        }
        for &l in &self.length_scales {
            check_positive(l, "length scale")?;
        }
        check_positive(self.signal_variance, "signal variance")
    }

    /// Checks the kernel matches points of dimension `dim`.
    pub(crate) fn check_dim(&self, dim: usize) -> Result<()> {
        check_len(dim, self.dim(), "input dimension (kernel length scales)")
    }

    /// `k(a, b)`. Both slices must have `dim()` entries.
    pub fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        let r2: f64 = a
            .iter()
            .zip(b)
            .zip(&self.length_scales)
            .map(|((x, y), l)| {
                let t = (x - y) / l;
                t * t
            })
            .sum();
        self.signal_variance * self.kind.profile(r2)
    }

    /// Writes the points divided by the length scales (row-major, same shape)
    /// into `out`, so distances become plain Euclidean ones.
    pub(crate) fn scale_points(&self, data: &[f64], out: &mut Vec<f64>) {
        let d = self.dim();
        out.clear();
        out.reserve(data.len());
        for row in data.chunks_exact(d) {
            out.extend(row.iter().zip(&self.length_scales).map(|(x, l)| x / l));
        }
    }
}

crate::numerics::simd_dispatch!(
    /// `out[j] = |c_j - x|^2` for `p` points stored dimension-major in `soa`
    /// (`soa[d * p + j]` is coordinate `d` of point `j`).
    pub(crate) fn sq_dist_soa(soa: &[f64], x: &[f64], p: usize, out: &mut [f64]) => sq_dist_soa_impl
);

#[inline(always)]
fn sq_dist_soa_impl(soa: &[f64], x: &[f64], p: usize, out: &mut [f64]) {
    let out = &mut out[..p];
    out.fill(0.0);
    for (d, &xd) in x.iter().enumerate() {
        for (o, c) in out.iter_mut().zip(&soa[d * p..(d + 1) * p]) {
            let t = c - xd;
            *o += t * t;
        }
    }
}

/// Squared Euclidean distance of two equal-length slices.
#[inline]
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = x - y;
            t * t
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_start_at_one_and_decay() {
        for kind in KernelKind::ALL {
            assert!((kind.profile(0.0) - 1.0).abs() < 1e-15);
            let mut prev = 1.0;
            for i in 1..50 {
                let g = kind.profile((i as f64 * 0.2).powi(2));
                assert!(g < prev && g > 0.0, "{kind:?}");
                prev = g;
            }
        }
    }

    #[test]
    fn slope_matches_finite_difference_of_profile() {
        for kind in KernelKind::ALL {
            for &r in &[0.05, 0.3, 1.0, 2.7] {
                let h = 1e-6;
                let dg =
                    (kind.profile((r + h) * (r + h)) - kind.profile((r - h) * (r - h))) / (2.0 * h);
                let (g, slope) = kind.profile_and_slope(r * r);
                assert!((g - kind.profile(r * r)).abs() < 1e-15);
                assert!(
                    (slope - (-dg / r)).abs() < 1e-7 * (1.0 + slope),
                    "{kind:?} r={r}"
                );
            }
        }
    }

    #[test]
    fn matern_half_is_exponential_and_rbf_matches_eq4() {
        let k = Kernel::new(KernelKind::Matern12, vec![2.0, 0.5], 4.0).unwrap();
        let r = ((1.0f64 / 2.0).powi(2) + (0.25f64 / 0.5).powi(2)).sqrt();
        assert!((k.eval(&[0.0, 0.0], &[1.0, 0.25]) - 4.0 * (-r).exp()).abs() < 1e-14);
        let k = Kernel::new(KernelKind::Rbf, vec![1.0], 2.0).unwrap();
        assert!((k.eval(&[0.0], &[1.0]) - 2.0 * (-0.5f64).exp()).abs() < 1e-15);
        assert!(Kernel::new(KernelKind::Rbf, vec![0.0], 1.0).is_err());
        assert!(Kernel::new(KernelKind::Rbf, vec![1.0], f64::NAN).is_err());
        assert!(Kernel::new(KernelKind::Rbf, vec![], 1.0).is_err());
    }
}
