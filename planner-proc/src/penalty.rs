//! The distance penalty of Eq. 59, made total.

use serde::{Deserialize, Serialize};

/// Numerator of Eq. 59: `penalty(x) = 0.162 / (x - 0.23)^2`.
pub const PENALTY_SCALE: f64 = 0.162;
/// Pole of Eq. 59.
pub const PENALTY_OFFSET: f64 = 0.23;
/// Below this clearance Eq. 59 is replaced by its tangent line (see [`Penalty`]).
/// Any value in `(0.23, 0.41)` keeps Eq. 59 exact wherever a position does not
/// collide; 0.25 keeps it exact over most of the colliding band too.
pub const PENALTY_KNEE: f64 = 0.25;

/// The clearance penalty of Eq. 59, `scale / (x - offset)^2`, extended below
/// the `knee` by its tangent line there.
///
/// Eq. 59 itself has a pole at `x = 0.23` and *decreases* again below it, which
/// would make a position touching a wall look better than one 0.3 away. So for
/// `x < knee` the penalty continues linearly with the slope Eq. 59 has at the
/// knee: with the paper's numbers `penalty(0.25) = 405`, slope `-40500`, and
/// `penalty(0) = 10530`. The result is continuous, strictly decreasing in `x`
/// (closer is always worse), finite for every finite `x`, 0 at `x = +inf`, and
/// never NaN (NaN clearance is treated as 0, the worst case). Such positions
/// collide anyway (radius 0.41), so this only orders hopeless moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Penalty {
    /// Numerator (Eq. 59: 0.162).
    pub scale: f64,
    /// Pole (Eq. 59: 0.23).
    pub offset: f64,
    /// Where the tangent extension starts; must exceed `offset`.
    pub knee: f64,
}

impl Penalty {
    /// Eq. 59 with the paper's constants.
    pub const PAPER: Self = Self {
        scale: PENALTY_SCALE,
        offset: PENALTY_OFFSET,
        knee: PENALTY_KNEE,
    };

    /// Parameters usable: finite, `scale >= 0`, `knee > offset`.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.scale.is_finite()
            && self.offset.is_finite()
            && self.knee.is_finite()
            && self.scale >= 0.0
            && self.knee > self.offset
    }

    /// Eq. 59 proper (no extension): `scale / (x - offset)^2`.
    fn raw(&self, x: f64) -> f64 {
        let u = x - self.offset;
        self.scale / (u * u)
    }

    /// Derivative of Eq. 59 proper: `-2 scale / (x - offset)^3`.
    fn raw_slope(&self, x: f64) -> f64 {
        let u = x - self.offset;
        -2.0 * self.scale / (u * u * u)
    }

    /// The penalty for clearance `x`.
    #[must_use]
    pub fn value(&self, x: f64) -> f64 {
        let x = if x.is_nan() { 0.0 } else { x };
        if x >= self.knee {
            self.raw(x) // +inf gives 0
        } else {
            // -inf cannot come from a distance; clamp so the line stays finite.
            let x = x.max(-1e6);
            self.raw(self.knee) + self.raw_slope(self.knee) * (x - self.knee)
        }
    }

    /// d(penalty)/dx at clearance `x` (0 for NaN or infinite `x`).
    #[must_use]
    pub fn slope(&self, x: f64) -> f64 {
        if !x.is_finite() {
            0.0
        } else if x >= self.knee {
            self.raw_slope(x)
        } else {
            self.raw_slope(self.knee)
        }
    }
}

impl Default for Penalty {
    fn default() -> Self {
        Self::PAPER
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn paper_properties() {
        let p = Penalty::PAPER;
        // Sec. V-E: penalty(0.41) = 5 and d/dx at 0.41 + 0.5 is about -1.
        assert_abs_diff_eq!(p.value(0.41), 5.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.slope(0.91), -1.0, epsilon = 0.05);
        // The analytic slope agrees with a finite difference.
        let h = 1e-6;
        let fd = (p.value(0.91 + h) - p.value(0.91 - h)) / (2.0 * h);
        assert_abs_diff_eq!(fd, p.slope(0.91), epsilon = 1e-6);
        assert_eq!(p.value(f64::INFINITY), 0.0);
    }

    #[test]
    fn total_finite_and_ordered() {
        let p = Penalty::PAPER;
        assert_abs_diff_eq!(p.value(0.25), 405.0, epsilon = 1e-9);
        assert_abs_diff_eq!(p.value(0.0), 10530.0, epsilon = 1e-6);
        // Continuous at the knee.
        assert_abs_diff_eq!(p.value(0.25 - 1e-12), p.value(0.25), epsilon = 1e-6);
        // Strictly decreasing across the pole and the knee, never NaN or infinite.
        let mut last = f64::INFINITY;
        for i in 0..=3000 {
            let x = f64::from(i) * 1e-3; // 0 .. 3
            let v = p.value(x);
            assert!(v.is_finite(), "x {x}");
            assert!(v < last, "not decreasing at {x}");
            last = v;
        }
        assert_eq!(p.value(f64::NAN), p.value(0.0));
        assert!(p.value(f64::NEG_INFINITY).is_finite());
        assert!(p.value(0.23).is_finite());
    }
}
