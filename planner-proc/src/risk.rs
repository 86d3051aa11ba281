//! The collision term in expectation over the predicted outcome: the
//! paper's next step (Sec. VI-C: "If we consider the uncertainties for each
//! prediction, the methods would potentially have lesser collisions").
//!
//! Eq. 56 charges `k * collision(s, ŝ')`, 1 if the move to the predicted
//! position comes within the robot radius of a wall. The learners know more
//! than the mean: each gait's (dx, dy) has the model's variance (RTE's GP,
//! the mixture's total variance), so the risk planner charges
//! `k * P(the path comes within the radius of a wall)` under that
//! distribution, the expectation of the same 0/1 term. `k` stays the
//! paper's 100: taking the term in expectation adds no parameter, so none
//! had to be chosen (least of all on Table II), and with zero variance the
//! risk planner is the mean planner.
//!
//! The model of the perturbed path: the gait's end misses its mean by
//! `e ~ N(0, diag(var_dx, var_dy))` in the robot frame, and the point at
//! fraction `u` of the path by `u e` (the error builds up along the
//! execution). The path is the chord or the arc of [`crate::arc`], sampled
//! at its [`ARC_PIECES`] piece ends. At each sampled point `q` with nearest
//! wall at distance `c` along the unit normal `n` from the wall, the point
//! comes within the radius `r` when `n . u e < r - c`, probability
//! `Phi((r - c) / (u sigma_n))` with `sigma_n^2 = n' Sigma n` (one wall's
//! half-plane, locally). The path's probability is the largest of the
//! points': the points' errors are one error scaled, so near one wall the
//! events nest, and the union over walls on both sides is at most their
//! sum, at least their largest; the largest keeps the term a probability.
//! The mean path itself is tested exactly beforehand (a mean path that
//! collides has probability 1).

use maze::{Maze, Point};

use crate::arc::{ARC_PIECES, STRAIGHT_TURN, arc_polyline};

/// Standard deviations beyond which a wall is ignored: `Phi(-8)` is 6e-16,
/// below anything `k = 100` could make count against a heading of metres.
pub const NEGLIGIBLE_SIGMAS: f64 = 8.0;

/// One gait's predicted path and its uncertainty, in the world.
#[derive(Clone, Copy, Debug)]
pub struct PathUncertainty {
    /// Where the path starts (the robot's position).
    pub start: Point,
    /// Sine of the robot's heading.
    pub sin: f64,
    /// Cosine of the robot's heading.
    pub cos: f64,
    /// The predicted displacement, robot frame.
    pub local: [f64; 2],
    /// The predicted turn over the path, radians (0 or NaN: the chord).
    pub turn: f64,
    /// The model's variance of (dx, dy), robot frame.
    pub variance: [f64; 2],
    /// A lower bound on every path point's clearance minus the radius (the
    /// start's clearance less the radius and the move's length; 0 if not
    /// known to be positive): a path this far from every wall in
    /// [`NEGLIGIBLE_SIGMAS`] deviations is not evaluated point by point.
    pub free_reach: f64,
}

/// The standard normal distribution function.
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The probability that the path perturbed as the module says comes within
/// `radius` of a wall of `maze`, for a mean path that does not.
#[must_use]
pub fn collision_probability(maze: &Maze, path: &PathUncertainty, radius: f64) -> f64 {
    let [vx, vy] = path.variance;
    let sigma_max = vx.max(vy).max(0.0).sqrt();
    if sigma_max == 0.0 || path.free_reach > NEGLIGIBLE_SIGMAS * sigma_max {
        return 0.0;
    }
    let local = Point::from(path.local);
    let points = if path.turn.is_nan() || path.turn.abs() <= STRAIGHT_TURN {
        std::array::from_fn(|k| local * (k as f64 / ARC_PIECES as f64))
    } else {
        arc_polyline(local, path.turn)
    };
    let mut worst: f64 = 0.0;
    for (k, p) in points.iter().enumerate().skip(1) {
        let u = k as f64 / ARC_PIECES as f64;
        let q = path.start + p.rotated_sc(path.sin, path.cos);
        let Some((wall, c)) = maze.nearest_wall(q) else {
            return 0.0;
        };
        let margin = c - radius;
        if margin > NEGLIGIBLE_SIGMAS * u * sigma_max {
            continue;
        }
        let segment = maze.walls()[wall];
        let away = q - segment.at(segment.closest_param(q));
        let n = if c > 0.0 {
            away * (1.0 / c)
        } else {
            return 1.0;
        };
        // The normal in the robot frame, where the variances are.
        let (nx, ny) = (
            n.x * path.cos + n.y * path.sin,
            -n.x * path.sin + n.y * path.cos,
        );
        let sigma = u * (nx * nx * vx + ny * ny * vy).max(0.0).sqrt();
        let p = if sigma > 0.0 {
            normal_cdf(-margin / sigma)
        } else if margin < 0.0 {
            1.0
        } else {
            0.0
        };
        worst = worst.max(p);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(local: [f64; 2], variance: [f64; 2]) -> PathUncertainty {
        PathUncertainty {
            start: Point::new(0.0, 0.0),
            sin: 0.0,
            cos: 1.0,
            local,
            turn: 0.0,
            variance,
            free_reach: 0.0,
        }
    }

    #[test]
    fn the_normal_distribution_function_is_right_at_known_points() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-15);
        assert!((normal_cdf(1.959_963_984_540_054) - 0.975).abs() < 1e-12);
        assert!((normal_cdf(-1.0) - 0.158_655_253_931_457).abs() < 1e-12);
    }

    #[test]
    fn no_variance_no_risk_and_more_variance_more_risk() {
        let maze = Maze::paper();
        // A start in the maze's free space, moving along +x.
        let centre = maze.start_area().centre();
        let mut p = path([1.0, 0.0], [0.0, 0.0]);
        p.start = centre;
        assert_eq!(collision_probability(&maze, &p, 0.41), 0.0);
        let mut last = 0.0;
        for v in [0.01, 0.1, 1.0, 4.0] {
            p.variance = [v, v];
            let risk = collision_probability(&maze, &p, 0.41);
            assert!((0.0..=1.0).contains(&risk), "{risk}");
            assert!(risk >= last, "{v}: {risk} after {last}");
            last = risk;
        }
        assert!(last > 0.01, "{last}");
    }

    #[test]
    fn only_the_spread_towards_the_wall_counts() {
        let maze = Maze::paper();
        // Find a point whose nearest wall is straight up or down (the
        // normal along y): then variance along x alone is no risk.
        let centre = maze.start_area().centre();
        let (wall, c) = maze.nearest_wall(centre).unwrap();
        let s = maze.walls()[wall];
        let n = centre - s.at(s.closest_param(centre));
        let along = Point::new(-n.y, n.x) * (1.0 / c);
        let mut p = path([0.0, 0.0], [0.0, 0.0]);
        p.start = centre;
        // A short move along the wall, the robot heading along it too.
        let heading = along.y.atan2(along.x);
        (p.sin, p.cos) = heading.sin_cos();
        p.local = [0.2, 0.0];
        p.variance = [1.0, 0.0];
        let along_only = collision_probability(&maze, &p, c - 0.05);
        p.variance = [0.0, 1.0];
        let across = collision_probability(&maze, &p, c - 0.05);
        assert!(across > 0.4, "{across}");
        assert!(along_only < across, "{along_only} vs {across}");
    }
}
