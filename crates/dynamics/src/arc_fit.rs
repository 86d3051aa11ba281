//! Fitting the arc representation to a trajectory (Sec. IV-C, Eq. 32-35).
//!
//! 1. Fit a circle through the origin, (x - A)^2 + (y - B)^2 = A^2 + B^2
//!    (Eq. 32), by minimising the geometric loss of Eq. 33 over the centre
//!    (A, B) with bound-constrained L-BFGS-B (ganesh), analytic gradient, and
//!    |A|, |B| <= [`ArcFit::centre_bound`].
//! 2. omega by least squares of the per-step angle changes about the centre
//!    against the time steps (Eq. 34-35); v = |omega| sqrt(A^2 + B^2); phi from
//!    the direction of the centre (Eq. 35).
//!
//! Starting points: the loss is not convex in (A, B), so the optimiser runs
//! from several starts and keeps the lowest loss: the Kasa estimate (the
//! algebraic fit, Eq. 32 linearised; exact for noise-free arcs, biased on
//! short noisy ones, Sec. IV-C), the circle through the origin, the middle
//! sample and the last sample (robust on short arcs), and the two "straight
//! line" centres on the bound on either side of the chord (where the loss of a
//! straight or nearly straight trajectory is lowest). Each start is clamped
//! into the bounds.
//!
//! Why a bound (the paper's reason for L-BFGS-B): the loss of a straight line
//! keeps falling as the centre recedes to infinity, where omega would be 0 and
//! phi undefined. Bounding the centre keeps |omega| >= v / (sqrt 2 · bound) > 0.
//! The default bound of 1000 m leaves a sagitta of at most 6 mm over the
//! longest chord of the repertoire grid (4.8 sqrt 2 m, Sec. V-B), far below the
//! 0.3 m grid cells, so straight lines are reproduced as well as by a line.
//!
//! A robot that barely moves (every sample within
//! [`ArcFit::stationary_radius`] of the origin) has no meaningful circle: the
//! paper says omega must still be non-zero and phi may be anything. We assign
//! omega = [`ArcFit::stationary_omega`], point phi so that the arc ends at the
//! last sample, and choose v so that Eq. 37 reproduces the last sample's
//! distance exactly (v is then about distance / duration, i.e. tiny). The same
//! fallback catches the (degenerate) case of a fit whose omega comes out zero
//! or non-finite. A robot that moves a little more than that gets the ordinary
//! fit: its omega and phi are then dominated by noise, as the paper expects,
//! and Eq. 40 gives them large relative noises.

use crate::arc::{ArcParams, wrap_angle};
use crate::trajectory::{TrajectoryError, TrajectoryPoint, validate_trajectory};
use ganesh::algorithms::gradient::{
    LBFGSB, LBFGSBConfig, LBFGSBErrorMode, LBFGSBFTerminator, LBFGSBInfNormGTerminator,
};
use ganesh::core::{Callbacks, MaxSteps};
use ganesh::traits::{Algorithm, CostFunction, Gradient};
use ganesh::{DVector, Vector};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::f64::consts::FRAC_PI_2;
use thiserror::Error;

/// Default bound on |A| and |B|, metres (see the module documentation).
pub const DEFAULT_CENTRE_BOUND: f64 = 1000.0;
/// Default radius (metres) within which a trajectory counts as stationary.
pub const DEFAULT_STATIONARY_RADIUS: f64 = 1e-3;
/// Default omega (rad/s) assigned to a stationary robot (Sec. IV-C: non-zero
/// "to avoid zero division in further calculations").
pub const DEFAULT_STATIONARY_OMEGA: f64 = 1e-3;
/// Default cap on L-BFGS-B iterations per start.
pub const DEFAULT_MAX_ITERATIONS: usize = 500;
/// Default tolerance on the infinity norm of the projected gradient of Eq. 33.
pub const DEFAULT_GRADIENT_TOLERANCE: f64 = 1e-12;
/// Default tolerance on the change of the loss between iterations.
pub const DEFAULT_LOSS_TOLERANCE: f64 = 1e-18;

/// Distances below this (metres) count as zero in the geometry (a sample on
/// the centre, a centre on the origin).
const GEOMETRY_EPSILON: f64 = 1e-12;

/// How to fit an arc (all fields have named defaults, see [`Default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArcFit {
    /// Bound on |A| and |B|, metres.
    pub centre_bound: f64,
    /// A trajectory whose samples all lie within this distance (metres) of the
    /// origin is treated as stationary.
    pub stationary_radius: f64,
    /// omega (rad/s, positive) assigned to a stationary trajectory.
    pub stationary_omega: f64,
    /// Cap on L-BFGS-B iterations per start.
    pub max_iterations: usize,
    /// L-BFGS-B stops when the projected gradient's infinity norm is below this.
    pub gradient_tolerance: f64,
    /// L-BFGS-B stops when the loss changes by less than this in an iteration.
    pub loss_tolerance: f64,
}

impl Default for ArcFit {
    fn default() -> Self {
        Self {
            centre_bound: DEFAULT_CENTRE_BOUND,
            stationary_radius: DEFAULT_STATIONARY_RADIUS,
            stationary_omega: DEFAULT_STATIONARY_OMEGA,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            gradient_tolerance: DEFAULT_GRADIENT_TOLERANCE,
            loss_tolerance: DEFAULT_LOSS_TOLERANCE,
        }
    }
}

/// What kind of trajectory the fit found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ArcShape {
    /// A curve whose centre lies inside the bounds.
    Curved,
    /// The centre went to the bound: a straight or nearly straight line.
    Straight,
    /// The robot barely moved; omega is assigned, phi points at the last sample.
    Stationary,
}

/// The result of an arc fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArcFitResult {
    /// The fitted arc.
    pub params: ArcParams,
    /// Centre (A, B) of the fitted circle (for a stationary trajectory, the
    /// centre of the assigned arc).
    pub centre: [f64; 2],
    /// The geometric loss of Eq. 33 at `centre`, m^2.
    pub loss: f64,
    /// Root-mean-square distance (m) between each sample and the arc's position
    /// at the sample's time (Eq. 37): how well (v, omega, phi) replay the path.
    pub rms_residual: f64,
    /// What kind of trajectory this was.
    pub shape: ArcShape,
}

/// Why an arc cannot be fitted.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ArcFitError {
    /// The trajectory is unusable.
    #[error("cannot fit an arc: {0}")]
    Trajectory(#[from] TrajectoryError),
    /// The fit configuration is unusable.
    #[error("invalid arc-fit configuration: {0}")]
    InvalidConfig(String),
}

impl ArcParams {
    /// The centre of the arc's circle: at distance v/|omega| from the origin,
    /// a quarter turn from phi towards the side it turns to (inverse of Eq. 35).
    pub fn centre(&self) -> [f64; 2] {
        let radius = self.v / self.omega.abs();
        let side = if self.omega >= 0.0 {
            FRAC_PI_2
        } else {
            -FRAC_PI_2
        };
        let direction = self.phi + side;
        [radius * direction.cos(), radius * direction.sin()]
    }
}

/// The geometric loss of Eq. 33 for the circle through the origin with centre
/// `centre`: sum over samples of (distance to centre - radius)^2.
pub fn geometric_loss(points: &[[f64; 2]], centre: [f64; 2]) -> f64 {
    let radius = centre[0].hypot(centre[1]);
    points
        .iter()
        .map(|p| {
            let r = (p[0] - centre[0]).hypot(p[1] - centre[1]);
            (r - radius).powi(2)
        })
        .sum()
}

/// The gradient of [`geometric_loss`] in (A, B):
/// sum of 2 (r_i - R) ((A - x_i)/r_i - A/R, (B - y_i)/r_i - B/R), where a
/// vanishing r_i or R contributes 0 (the subgradient at the kink).
pub fn geometric_loss_gradient(points: &[[f64; 2]], centre: [f64; 2]) -> [f64; 2] {
    let [a, b] = centre;
    let radius = a.hypot(b);
    let (ra, rb) = if radius > GEOMETRY_EPSILON {
        (a / radius, b / radius)
    } else {
        (0.0, 0.0)
    };
    let mut gradient = [0.0, 0.0];
    for p in points {
        let r = (p[0] - a).hypot(p[1] - b);
        if r <= GEOMETRY_EPSILON {
            continue;
        }
        let scale = 2.0 * (r - radius);
        gradient[0] += scale * ((a - p[0]) / r - ra);
        gradient[1] += scale * ((b - p[1]) / r - rb);
    }
    gradient
}

/// The Kasa (algebraic) circle fit constrained through the origin: minimises
/// the sum of (x^2 + y^2 - 2 A x - 2 B y)^2, a 2x2 linear least-squares
/// problem. Exact for noise-free arcs but biased towards small circles on
/// short noisy arcs (Sec. IV-C and its ref. 36); used as a starting point and
/// as a reference.
/// `None` when the samples are (nearly) collinear with the origin.
pub fn kasa_centre(points: &[[f64; 2]]) -> Option<[f64; 2]> {
    let (mut sxx, mut sxy, mut syy, mut sxq, mut syq) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let q = p[0] * p[0] + p[1] * p[1];
        sxx += p[0] * p[0];
        sxy += p[0] * p[1];
        syy += p[1] * p[1];
        sxq += p[0] * q;
        syq += p[1] * q;
    }
    let det = sxx * syy - sxy * sxy;
    // Relative test: det / (trace^2 / 4) is 0 for collinear samples.
    let scale = 0.25 * (sxx + syy).powi(2);
    if scale.is_nan() || scale <= 0.0 || det.abs() <= 1e-12 * scale {
        return None;
    }
    let a = 0.5 * (syy * sxq - sxy * syq) / det;
    let b = 0.5 * (sxx * syq - sxy * sxq) / det;
    (a.is_finite() && b.is_finite()).then_some([a, b])
}

/// The circle through the origin, `p` and `q`; `None` if the three are collinear.
fn circle_through_origin(p: [f64; 2], q: [f64; 2]) -> Option<[f64; 2]> {
    // 2 A x + 2 B y = x^2 + y^2 for both points.
    let det = 2.0 * (p[0] * q[1] - p[1] * q[0]);
    let scale = (p[0].hypot(p[1]) * q[0].hypot(q[1])).max(f64::MIN_POSITIVE);
    if det.abs() <= 1e-9 * scale {
        return None;
    }
    let pq = p[0] * p[0] + p[1] * p[1];
    let qq = q[0] * q[0] + q[1] * q[1];
    let a = (pq * q[1] - qq * p[1]) / det;
    let b = (qq * p[0] - pq * q[0]) / det;
    (a.is_finite() && b.is_finite()).then_some([a, b])
}

/// Eq. 33 as a ganesh problem.
struct CircleLoss<'a> {
    points: &'a [[f64; 2]],
}

impl CostFunction for CircleLoss<'_> {
    fn evaluate(&self, x: &Vector<f64>, _: &()) -> Result<f64, Infallible> {
        Ok(geometric_loss(self.points, [x.get(0), x.get(1)]))
    }
}

impl Gradient for CircleLoss<'_> {
    fn gradient(&self, x: &Vector<f64>, _: &()) -> Result<Vector<f64>, Infallible> {
        let g = geometric_loss_gradient(self.points, [x.get(0), x.get(1)]);
        Ok(Vector::from_vec(vec![g[0], g[1]]))
    }
}

impl ArcFit {
    fn validate(&self) -> Result<(), ArcFitError> {
        let positive = |name: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ArcFitError::InvalidConfig(format!(
                    "{name} must be finite and positive, got {value}"
                )))
            }
        };
        positive("centre_bound", self.centre_bound)?;
        positive("stationary_radius", self.stationary_radius)?;
        positive("stationary_omega", self.stationary_omega)?;
        positive("gradient_tolerance", self.gradient_tolerance)?;
        positive("loss_tolerance", self.loss_tolerance)?;
        if self.max_iterations == 0 {
            return Err(ArcFitError::InvalidConfig(
                "max_iterations must be at least 1".into(),
            ));
        }
        Ok(())
    }

    fn clamp(&self, centre: [f64; 2]) -> [f64; 2] {
        let b = self.centre_bound;
        [centre[0].clamp(-b, b), centre[1].clamp(-b, b)]
    }

    /// The starting centres described in the module documentation.
    fn starts(&self, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut starts = Vec::with_capacity(4);
        if let Some(kasa) = kasa_centre(points) {
            starts.push(self.clamp(kasa));
        }
        let last = points[points.len() - 1];
        let middle = points[points.len() / 2];
        if let Some(three_point) = circle_through_origin(middle, last) {
            starts.push(self.clamp(three_point));
        }
        // The farthest sample fixes the chord; the straight-line centres lie on
        // its perpendicular through the origin, pushed out to the bound.
        let far = points.iter().copied().fold([0.0_f64, 0.0], |best, p| {
            if p[0].hypot(p[1]) > best[0].hypot(best[1]) {
                p
            } else {
                best
            }
        });
        let length = far[0].hypot(far[1]);
        if length > 0.0 {
            let normal = [-far[1] / length, far[0] / length];
            let reach = self.centre_bound / normal[0].abs().max(normal[1].abs());
            for side in [1.0, -1.0] {
                starts.push(self.clamp([side * reach * normal[0], side * reach * normal[1]]));
            }
        }
        starts
    }

    /// Minimises Eq. 33 from one start with L-BFGS-B.
    fn minimise_from(&self, points: &[[f64; 2]], start: [f64; 2]) -> ([f64; 2], f64) {
        let b = self.centre_bound;
        let problem = CircleLoss { points };
        let start_loss = geometric_loss(points, start);
        let config = LBFGSBConfig::<f64>::default()
            .with_bounds([(-b, b), (-b, b)])
            .map(|c| c.with_error_mode(LBFGSBErrorMode::Skip));
        let (Ok(config), Ok(g_stop), Ok(f_stop)) = (
            config,
            LBFGSBInfNormGTerminator::new(self.gradient_tolerance),
            LBFGSBFTerminator::new(self.loss_tolerance),
        ) else {
            // Unreachable after `validate`; keep the start rather than panic.
            return (start, start_loss);
        };
        let callbacks = Callbacks::empty()
            .with_terminator(g_stop)
            .with_terminator(f_stop)
            .with_terminator(MaxSteps(self.max_iterations));
        let summary = LBFGSB::<f64>::default().process(
            &problem,
            &(),
            Vector::from_storage(DVector::from_vec(vec![start[0], start[1]])),
            config,
            callbacks,
        );
        match summary {
            Ok(summary) => {
                let centre = self.clamp([summary.x.get(0), summary.x.get(1)]);
                let loss = geometric_loss(points, centre);
                if loss.is_finite() && loss <= start_loss {
                    (centre, loss)
                } else {
                    (start, start_loss)
                }
            }
            Err(never) => match never {},
        }
    }

    /// Fits (v, omega, phi) to `trajectory` (Sec. IV-C).
    ///
    /// Errors for an unusable trajectory (too short, NaN or infinite values,
    /// not starting at the origin, time not increasing) or configuration.
    pub fn fit(&self, trajectory: &[TrajectoryPoint]) -> Result<ArcFitResult, ArcFitError> {
        self.validate()?;
        validate_trajectory(trajectory)?;
        let points: Vec<[f64; 2]> = trajectory.iter().map(|p| [p.x, p.y]).collect();
        let reach = points.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
        if reach < self.stationary_radius {
            return Ok(self.stationary(trajectory, &points));
        }
        let (centre, loss) = self
            .starts(&points)
            .into_iter()
            .map(|start| self.minimise_from(&points, start))
            .fold(
                None,
                |best: Option<([f64; 2], f64)>, candidate| match best {
                    Some(best) if best.1 <= candidate.1 => Some(best),
                    _ => Some(candidate),
                },
            )
            .unwrap_or(([0.0, self.centre_bound], f64::INFINITY));
        let omega = angular_velocity(trajectory, centre);
        if !(omega.is_finite() && omega != 0.0) {
            return Ok(self.stationary(trajectory, &points));
        }
        let (a, b) = (centre[0], centre[1]);
        let v = omega.abs() * a.hypot(b);
        let side = if omega > 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 };
        let phi = wrap_angle((-b).atan2(-a) + side);
        let params = ArcParams::new(v, omega, phi);
        let on_bound = a.abs() >= self.centre_bound * (1.0 - 1e-9)
            || b.abs() >= self.centre_bound * (1.0 - 1e-9);
        Ok(ArcFitResult {
            params,
            centre,
            loss,
            rms_residual: rms_residual(trajectory, &params),
            shape: if on_bound {
                ArcShape::Straight
            } else {
                ArcShape::Curved
            },
        })
    }

    /// The stationary case (see the module documentation).
    fn stationary(&self, trajectory: &[TrajectoryPoint], points: &[[f64; 2]]) -> ArcFitResult {
        let last = trajectory[trajectory.len() - 1];
        let omega = self.stationary_omega;
        let half_turn = 0.5 * omega * last.t;
        let distance = last.x.hypot(last.y);
        let direction = if distance > 0.0 {
            last.y.atan2(last.x)
        } else {
            0.0
        };
        // Eq. 37 in chord form: distance = v t sinc(omega t / 2).
        let sinc = if half_turn.abs() > 0.0 {
            half_turn.sin() / half_turn
        } else {
            1.0
        };
        // sinc is about 1 for a small stationary omega; a huge configured one
        // could make it vanish, so fall back to distance / duration there.
        let v = if sinc > 1e-3 {
            distance / (last.t * sinc)
        } else {
            distance / last.t
        };
        let params = ArcParams::new(v, omega, wrap_angle(direction - half_turn));
        let centre = params.centre();
        ArcFitResult {
            params,
            centre,
            loss: geometric_loss(points, centre),
            rms_residual: rms_residual(trajectory, &params),
            shape: ArcShape::Stationary,
        }
    }
}

/// omega by Eq. 34-35: the signed angle each step turns about `centre`
/// (anticlockwise positive), regressed on the time steps through the origin,
/// omega = sum(dtheta dt) / sum(dt^2).
///
/// Eq. 34 gives the sine of the step angle from the cross product; we take
/// atan2(cross, dot), which has the same sign and equals arcsin of Eq. 34 for
/// steps under 90 deg (always the case at simulator sampling rates) while
/// staying exact beyond. Steps touching the centre are skipped.
pub fn angular_velocity(trajectory: &[TrajectoryPoint], centre: [f64; 2]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for pair in trajectory.windows(2) {
        let (p, q) = (pair[0], pair[1]);
        let u = [p.x - centre[0], p.y - centre[1]];
        let w = [q.x - centre[0], q.y - centre[1]];
        if u[0].hypot(u[1]) <= GEOMETRY_EPSILON || w[0].hypot(w[1]) <= GEOMETRY_EPSILON {
            continue;
        }
        let cross = u[0] * w[1] - u[1] * w[0];
        let dot = u[0] * w[0] + u[1] * w[1];
        let dtheta = cross.atan2(dot);
        let dt = q.t - p.t;
        num += dtheta * dt;
        den += dt * dt;
    }
    if den > 0.0 { num / den } else { 0.0 }
}

/// Root-mean-square distance between the samples and the arc's positions at
/// the same times (Eq. 37).
pub fn rms_residual(trajectory: &[TrajectoryPoint], params: &ArcParams) -> f64 {
    let sum: f64 = trajectory
        .iter()
        .map(|p| {
            let q = params.position_at(p.t);
            (p.x - q[0]).powi(2) + (p.y - q[1]).powi(2)
        })
        .sum();
    (sum / trajectory.len() as f64).sqrt()
}

/// [`ArcFit::fit`] with the default configuration.
pub fn fit_arc(trajectory: &[TrajectoryPoint]) -> Result<ArcFitResult, ArcFitError> {
    ArcFit::default().fit(trajectory)
}
