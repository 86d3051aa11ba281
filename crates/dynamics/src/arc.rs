//! The arc-based dynamics representation (Sec. IV-C): parameters, the endpoint
//! map (Eq. 37) and the relative measurement noises (Eq. 38-40).
//!
//! The fit of the parameters to a trajectory lives in [`crate::arc_fit`].

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Length of one execution in seconds (Sec. V-B: each gait runs for 4 s); the
/// default time at which Eq. 37 and Eq. 40 are evaluated.
pub const EXECUTION_DURATION: f64 = 4.0;

/// Wraps an angle in radians into (-pi, pi], i.e. (-180, 180] degrees.
///
/// Used for the direction phi and for angular distortions (Sec. V-C: a baseline
/// of 30 deg and an outcome of 330 deg give a distortion of -60 deg, not 300),
/// and by the robot for the yaw change of an execution. Non-finite input gives
/// NaN.
///
/// The arithmetic is part of the results (it is bit for bit what the yaw
/// changes and fitted arcs were computed with): `angle + pi` is rounded
/// before the reduction, so an angle already in range may move by up to an
/// ulp of pi (0.1 gives 0.1 + 8e-17), and the floats either side of pi give
/// pi (`angle + pi` rounds to 2 pi).
///
/// `maze::wrap_angle` (the maze's headings) is the same rule with other
/// rounding (it reduces first: 0.1 stays 0.1, -0.1 moves, and the float just
/// above pi gives the float just above -pi, not pi); the two cannot be merged
/// without changing results, see the tests pinning both.
#[must_use]
pub fn wrap_angle(angle: f64) -> f64 {
    if !angle.is_finite() {
        return f64::NAN;
    }
    let two_pi = 2.0 * PI;
    // rem_euclid lands in [0, 2 pi); shift so the result lands in (-pi, pi].
    let wrapped = (angle + PI).rem_euclid(two_pi) - PI;
    if wrapped <= -PI {
        wrapped + two_pi
    } else {
        wrapped
    }
}

/// The parameters of an arc trajectory (Fig. 2): tangential speed `v` (m/s,
/// never negative), angular velocity `omega` (rad/s, positive anticlockwise,
/// never zero for a fitted arc) and initial direction of motion `phi`
/// (radians in (-pi, pi], 0 = forward, pi/2 = left).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArcParams {
    /// Tangential speed, m/s.
    pub v: f64,
    /// Angular velocity, rad/s, positive anticlockwise.
    pub omega: f64,
    /// Direction of motion at the start, radians in (-pi, pi].
    pub phi: f64,
}

/// The squared sensitivities of the endpoint (x̂, ŷ) of Eq. 37 to each arc
/// parameter: `(∂x̂/∂p)^2 + (∂ŷ/∂p)^2` for p = v, omega, phi (the
/// denominators of Eq. 40 without their epsilons).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EndpointSensitivity {
    /// For v: (m/s)^-2 m^2, i.e. s^2.
    pub v: f64,
    /// For omega: m^2 s^2.
    pub omega: f64,
    /// For phi: m^2.
    pub phi: f64,
}

/// Relative noise variances of the three arc parameters (Eq. 40): only their
/// ratios between gaits in one environment mean anything.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArcRelativeNoise {
    /// Relative variance of v.
    pub v: f64,
    /// Relative variance of omega.
    pub omega: f64,
    /// Relative variance of phi.
    pub phi: f64,
}

/// Epsilon added to the v sensitivity in Eq. 40 (units s^2). A gait's
/// sensitivity to v is (t sinc(omega t / 2))^2, about 16 s^2 at 4 s, so this
/// only matters for arcs that wrap round whole circles.
pub const NOISE_EPSILON_V: f64 = 1e-4;
/// Epsilon added to the omega sensitivity in Eq. 40 (units m^2 s^2): keeps the
/// relative noise finite for a gait that does not move (sensitivity v^2 t^4 / 4
/// for a straight line: 6.4e-5 at 1 mm/s over 4 s).
pub const NOISE_EPSILON_OMEGA: f64 = 1e-4;
/// Epsilon added to the phi sensitivity in Eq. 40 (units m^2): keeps the
/// relative noise finite for a gait that does not move (sensitivity
/// (v t sinc)^2, the squared chord length: 1e-4 for a 1 cm chord).
pub const NOISE_EPSILON_PHI: f64 = 1e-4;

/// The epsilons of Eq. 40, with the paper's defaults given by [`Default`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseEpsilons {
    /// Added to the v sensitivity.
    pub v: f64,
    /// Added to the omega sensitivity.
    pub omega: f64,
    /// Added to the phi sensitivity.
    pub phi: f64,
}

impl Default for NoiseEpsilons {
    fn default() -> Self {
        Self {
            v: NOISE_EPSILON_V,
            omega: NOISE_EPSILON_OMEGA,
            phi: NOISE_EPSILON_PHI,
        }
    }
}

/// sin(u) / u, with its limit 1 at 0 (series below 1e-4, where it is exact to
/// double precision).
fn sinc(u: f64) -> f64 {
    if u.abs() < 1e-4 {
        1.0 - u * u / 6.0
    } else {
        u.sin() / u
    }
}

/// The derivative of [`sinc`]: (u cos u - sin u) / u^2, with its series near 0.
fn sinc_derivative(u: f64) -> f64 {
    if u.abs() < 1e-3 {
        -u / 3.0 + u * u * u / 30.0
    } else {
        (u * u.cos() - u.sin()) / (u * u)
    }
}

impl ArcParams {
    /// The arc `(v, omega, phi)`.
    pub const fn new(v: f64, omega: f64, phi: f64) -> Self {
        Self { v, omega, phi }
    }

    /// All three parameters are finite.
    pub fn is_finite(&self) -> bool {
        self.v.is_finite() && self.omega.is_finite() && self.phi.is_finite()
    }

    /// The position (x̂(t), ŷ(t)) on the arc at time `t` (Eq. 37):
    ///
    /// x̂ = v/omega [sin(omega t + phi) - sin phi],
    /// ŷ = v/omega [cos phi - cos(omega t + phi)].
    ///
    /// Computed in the equivalent chord form x̂ = v t sinc(omega t/2) cos(phi +
    /// omega t/2) (and sin for ŷ), which has no cancellation for small omega and
    /// is the straight line v t (cos phi, sin phi) at omega = 0.
    pub fn position_at(&self, t: f64) -> [f64; 2] {
        let half_turn = 0.5 * self.omega * t;
        let chord = self.v * t * sinc(half_turn);
        let heading = self.phi + half_turn;
        [chord * heading.cos(), chord * heading.sin()]
    }

    /// The Jacobian of [`Self::position_at`] with respect to (v, omega,
    /// phi): `[d/dv, d/domega, d/dphi]`, each an (x, y) pair, in the chord
    /// form (no cancellation for small omega). The gradient of Eq. 55's
    /// descent.
    pub fn position_jacobian(&self, t: f64) -> [[f64; 2]; 3] {
        let u = 0.5 * self.omega * t;
        let (s, ds) = (sinc(u), sinc_derivative(u));
        let (sin, cos) = (self.phi + u).sin_cos();
        let vt = self.v * t;
        [
            [t * s * cos, t * s * sin],
            [
                0.5 * t * vt * (ds * cos - s * sin),
                0.5 * t * vt * (ds * sin + s * cos),
            ],
            [-vt * s * sin, vt * s * cos],
        ]
    }

    /// The endpoint after the standard execution ([`EXECUTION_DURATION`]).
    pub fn endpoint(&self) -> [f64; 2] {
        self.position_at(EXECUTION_DURATION)
    }

    /// The heading of the robot's motion at time `t`: phi + omega t, wrapped.
    pub fn heading_at(&self, t: f64) -> f64 {
        wrap_angle(self.phi + self.omega * t)
    }

    /// Squared sensitivities of the endpoint at time `t` to v, omega and phi
    /// (analytic derivatives of Eq. 37).
    ///
    /// With u = omega t/2 and s = sinc(u): |∂/∂v|^2 = t^2 s^2,
    /// |∂/∂phi|^2 = v^2 t^2 s^2 and |∂/∂omega|^2 = v^2 t^4 (s'^2 + s^2) / 4.
    pub fn endpoint_sensitivity(&self, t: f64) -> EndpointSensitivity {
        let u = 0.5 * self.omega * t;
        let s = sinc(u);
        let ds = sinc_derivative(u);
        let v2 = self.v * self.v;
        let t2 = t * t;
        EndpointSensitivity {
            v: t2 * s * s,
            omega: v2 * t2 * t2 * (ds * ds + s * s) / 4.0,
            phi: v2 * t2 * s * s,
        }
    }

    /// Relative noise variances of (v, omega, phi) at time `t` (Eq. 40):
    /// 1 / (sensitivity + epsilon) for each parameter.
    pub fn relative_noise(&self, t: f64, epsilons: &NoiseEpsilons) -> ArcRelativeNoise {
        let s = self.endpoint_sensitivity(t);
        ArcRelativeNoise {
            v: 1.0 / (s.v + epsilons.v),
            omega: 1.0 / (s.omega + epsilons.omega),
            phi: 1.0 / (s.phi + epsilons.phi),
        }
    }

    /// [`Self::relative_noise`] at the standard execution duration with the
    /// default epsilons.
    pub fn default_relative_noise(&self) -> ArcRelativeNoise {
        self.relative_noise(EXECUTION_DURATION, &NoiseEpsilons::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn the_position_jacobian_matches_finite_differences() {
        for arc in [
            ArcParams::new(0.6, 0.3, 0.4),
            ArcParams::new(0.2, -1.1, -2.5),
            ArcParams::new(0.5, 1e-7, 1.0),
        ] {
            let jac = arc.position_jacobian(EXECUTION_DURATION);
            let h = 1e-6;
            for (p, column) in jac.iter().enumerate() {
                let shifted = |d: f64| {
                    let mut a = arc;
                    match p {
                        0 => a.v += d,
                        1 => a.omega += d,
                        _ => a.phi += d,
                    }
                    a.endpoint()
                };
                let (plus, minus) = (shifted(h), shifted(-h));
                for k in 0..2 {
                    let numeric = (plus[k] - minus[k]) / (2.0 * h);
                    assert!(
                        (numeric - column[k]).abs() < 1e-6,
                        "{arc:?} d/d{p} [{k}]: {numeric} vs {}",
                        column[k]
                    );
                }
            }
        }
    }

    /// Eq. 37 exactly as the paper writes it.
    fn paper_endpoint(arc: &ArcParams, t: f64) -> [f64; 2] {
        let r = arc.v / arc.omega;
        [
            r * ((arc.omega * t + arc.phi).sin() - arc.phi.sin()),
            r * (arc.phi.cos() - (arc.omega * t + arc.phi).cos()),
        ]
    }

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        assert_relative_eq!(wrap_angle(0.0), 0.0);
        assert_relative_eq!(wrap_angle(PI), PI);
        assert_relative_eq!(wrap_angle(-PI), PI);
        assert_relative_eq!(wrap_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_relative_eq!(
            wrap_angle(-60f64.to_radians() + 2.0 * PI),
            -60f64.to_radians(),
            epsilon = 1e-12
        );
        // Sec. V-C's example: 330 deg - 30 deg wraps to -60 deg.
        assert_relative_eq!(
            wrap_angle(330f64.to_radians() - 30f64.to_radians()),
            -60f64.to_radians(),
            epsilon = 1e-12
        );
        assert_relative_eq!(wrap_angle(-7.0 * PI / 2.0), PI / 2.0, epsilon = 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
        assert!(wrap_angle(f64::NEG_INFINITY).is_nan());
        for k in -50..50 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI);
            // a and w differ by a whole number of turns.
            let turns = (a - w) / (2.0 * PI);
            assert_relative_eq!(turns, turns.round(), epsilon = 1e-9);
        }
    }

    /// The exact values at the ends of the interval and the rounding inside it,
    /// bit for bit: the yaw change of every execution and every fitted phi go
    /// through this arithmetic, so a change here changes results. (The maze's
    /// `wrap_angle` rounds differently; its own test pins its values.)
    #[test]
    fn wrap_angle_is_bit_exact_at_the_ends_and_inside() {
        let bits = |x: f64| wrap_angle(x).to_bits();
        // The ends: -pi maps to pi, pi stays, and pi's neighbours on either
        // side (and -pi's outside) land on pi too: the shifted angle rounds
        // to 2 pi (a tie, to even), which reduces to 0.
        assert_eq!(bits(PI), PI.to_bits());
        assert_eq!(bits(-PI), PI.to_bits());
        assert_eq!(bits(PI.next_up()), PI.to_bits());
        assert_eq!(bits(PI.next_down()), PI.to_bits());
        assert_eq!(bits((-PI).next_down()), PI.to_bits());
        assert_eq!(bits((-PI).next_up()), (-PI).next_up().to_bits());
        assert_eq!(bits(3.0 * PI), PI.to_bits());
        assert_eq!(bits(-3.0 * PI), PI.to_bits());
        // Zero and tiny angles: both signs of zero give +0; a tiny angle is
        // absorbed by the shift.
        assert_eq!(bits(0.0), 0.0f64.to_bits());
        assert_eq!(bits(-0.0), 0.0f64.to_bits());
        assert_eq!(bits(1e-20), 0.0f64.to_bits());
        assert_eq!(bits(-1e-20), 0.0f64.to_bits());
        // Inside the interval the shift by pi rounds.
        assert_eq!(wrap_angle(0.1), 0.100_000_000_000_000_09);
        assert_eq!(wrap_angle(-0.1), -0.100_000_000_000_000_09);
        assert_eq!(wrap_angle(1.0), 1.0);
        assert_eq!(wrap_angle(-3.0), -3.0);
        // Whole turns away.
        assert_eq!(wrap_angle(0.1 + 2.0 * PI), 0.099_999_999_999_999_64);
        assert_eq!(wrap_angle(-0.5 - 4.0 * PI), -0.5);
    }

    #[test]
    fn chord_form_matches_the_paper_form() {
        for arc in [
            ArcParams::new(0.5, 30f64.to_radians(), 90f64.to_radians()),
            ArcParams::new(0.5, 30f64.to_radians(), 0.0),
            ArcParams::new(1.2, -0.7, -2.5),
            ArcParams::new(0.3, 2.5, 1.0),
            ArcParams::new(0.8, 1e-3, 0.4),
        ] {
            for t in [0.0, 0.5, 2.0, 4.0] {
                let ours = arc.position_at(t);
                let paper = paper_endpoint(&arc, t);
                assert_relative_eq!(ours[0], paper[0], epsilon = 1e-9);
                assert_relative_eq!(ours[1], paper[1], epsilon = 1e-9);
            }
        }
    }

    #[test]
    fn figure_2_curves() {
        // Curve 2: v 0.25, omega 0, phi 90 deg: a straight line 1 m to the left.
        let straight = ArcParams::new(0.25, 0.0, 90f64.to_radians());
        let end = straight.endpoint();
        assert_relative_eq!(end[0], 0.0, epsilon = 1e-12);
        assert_relative_eq!(end[1], 1.0, epsilon = 1e-12);
        // Curve 3: v 0.5, omega 30 deg/s, phi 0: starts forward, turns left by 120 deg.
        let curve = ArcParams::new(0.5, 30f64.to_radians(), 0.0);
        let r = 0.5 / 30f64.to_radians();
        let end = curve.endpoint();
        assert_relative_eq!(end[0], r * 120f64.to_radians().sin(), epsilon = 1e-12);
        assert_relative_eq!(
            end[1],
            r * (1.0 - 120f64.to_radians().cos()),
            epsilon = 1e-12
        );
        assert_relative_eq!(curve.heading_at(4.0), 120f64.to_radians(), epsilon = 1e-12);
    }

    #[test]
    fn sensitivities_match_finite_differences() {
        let h = 1e-6;
        for arc in [
            ArcParams::new(0.5, 0.52, 1.57),
            ArcParams::new(1.3, -0.2, -0.3),
            ArcParams::new(0.7, 1e-5, 2.0),
            ArcParams::new(0.9, -3.0, 0.1),
        ] {
            let t = EXECUTION_DURATION;
            let diff = |f: &dyn Fn(f64) -> ArcParams, p: f64| {
                let plus = f(p + h).position_at(t);
                let minus = f(p - h).position_at(t);
                let dx = (plus[0] - minus[0]) / (2.0 * h);
                let dy = (plus[1] - minus[1]) / (2.0 * h);
                dx * dx + dy * dy
            };
            let s = arc.endpoint_sensitivity(t);
            let dv = diff(&|v| ArcParams { v, ..arc }, arc.v);
            let dw = diff(&|omega| ArcParams { omega, ..arc }, arc.omega);
            let dp = diff(&|phi| ArcParams { phi, ..arc }, arc.phi);
            assert_relative_eq!(s.v, dv, max_relative = 1e-6);
            assert_relative_eq!(s.omega, dw, max_relative = 1e-6);
            assert_relative_eq!(s.phi, dp, max_relative = 1e-6);
        }
    }

    #[test]
    fn relative_noise_is_larger_for_slow_gaits_and_finite_when_still() {
        let fast = ArcParams::new(1.0, 0.3, 0.0).default_relative_noise();
        let slow = ArcParams::new(0.05, 0.3, 0.0).default_relative_noise();
        assert!(slow.phi > fast.phi && slow.omega > fast.omega);
        // v's sensitivity does not depend on v.
        assert_relative_eq!(slow.v, fast.v, max_relative = 1e-12);
        let still = ArcParams::new(0.0, 1e-3, 0.0).default_relative_noise();
        assert_relative_eq!(still.phi, 1.0 / NOISE_EPSILON_PHI);
        assert_relative_eq!(still.omega, 1.0 / NOISE_EPSILON_OMEGA);
        assert!(still.v.is_finite());
    }
}
