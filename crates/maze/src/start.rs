//! Poses, the start area and the seeded sampler of start poses (Sec. VI-C, Fig. 18).

use crate::geometry::{Point, wrap_angle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Standard deviation of the start heading, in degrees: theta ~ N(0, 30 deg)
/// (Fig. 18 caption, Sec. VI-C).
pub const START_HEADING_STD_DEG: f64 = 30.0;

/// A position and heading in the maze plane. `theta` is in radians,
/// counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Horizontal position.
    pub x: f64,
    /// Vertical position.
    pub y: f64,
    /// Heading in radians, counter-clockwise from +x.
    pub theta: f64,
}

impl Pose {
    /// The pose `(x, y, theta)`.
    #[must_use]
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The position part.
    #[must_use]
    pub const fn position(&self) -> Point {
        Point::new(self.x, self.y)
    }

    /// All three components finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Map a point given in this pose's frame (x forward, y to the left) to the
    /// maze frame: `position + R(theta) * local` (Eq. 57).
    #[must_use]
    pub fn to_world(&self, local: Point) -> Point {
        self.position() + local.rotated(self.theta)
    }
}

/// An axis-aligned rectangle `[min.x, max.x] x [min.y, max.y]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower-left corner.
    pub min: Point,
    /// Upper-right corner.
    pub max: Point,
}

impl Rect {
    /// The rectangle with corners `min` and `max`.
    #[must_use]
    pub const fn new(min: Point, max: Point) -> Self {
        Self { min, max }
    }

    /// Extent along x.
    #[must_use]
    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }

    /// Extent along y.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }

    /// Centre of the rectangle.
    #[must_use]
    pub fn centre(&self) -> Point {
        Point::new(
            0.5 * (self.min.x + self.max.x),
            0.5 * (self.min.y + self.max.y),
        )
    }

    /// `p` lies in the closed rectangle.
    #[must_use]
    pub fn contains(&self, p: Point) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// The four corners, counter-clockwise from `min`.
    #[must_use]
    pub fn corners(&self) -> [Point; 4] {
        [
            self.min,
            Point::new(self.max.x, self.min.y),
            self.max,
            Point::new(self.min.x, self.max.y),
        ]
    }

    /// A uniform point of the rectangle.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Point {
        let u: f64 = rng.random();
        let v: f64 = rng.random();
        // Written as a convex combination so the result never leaves [min, max].
        Point::new(
            (1.0 - u) * self.min.x + u * self.max.x,
            (1.0 - v) * self.min.y + v * self.max.y,
        )
    }
}

/// A standard normal draw (Box-Muller; one value per call, so the stream of
/// draws per seed is simple and stable).
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // 1 - [0, 1) = (0, 1]: ln never sees 0.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Draw a start pose: position uniform in `area`, heading ~ N(0, `heading_std`)
/// (radians), wrapped into `(-pi, pi]`.
pub fn sample_pose<R: Rng + ?Sized>(area: &Rect, heading_std: f64, rng: &mut R) -> Pose {
    let p = area.sample(rng);
    let theta = wrap_angle(heading_std * standard_normal(rng));
    Pose::new(p.x, p.y, theta)
}

/// A reproducible stream of start poses: ChaCha8 seeded from a `u64`, so the
/// same seed gives the same poses on every machine.
#[derive(Debug, Clone)]
pub struct StartSampler {
    area: Rect,
    heading_std: f64,
    rng: ChaCha8Rng,
}

impl StartSampler {
    /// Poses in `area` with the paper's heading spread (30 deg).
    #[must_use]
    pub fn new(area: Rect, seed: u64) -> Self {
        Self {
            area,
            heading_std: START_HEADING_STD_DEG.to_radians(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Use another heading standard deviation (radians; negative or non-finite
    /// values are replaced by 0, i.e. every pose faces +x).
    #[must_use]
    pub fn with_heading_std(mut self, heading_std: f64) -> Self {
        self.heading_std = if heading_std.is_finite() && heading_std > 0.0 {
            heading_std
        } else {
            0.0
        };
        self
    }

    /// The next start pose.
    pub fn next_pose(&mut self) -> Pose {
        sample_pose(&self.area, self.heading_std, &mut self.rng)
    }
}

impl Iterator for StartSampler {
    type Item = Pose;
    fn next(&mut self) -> Option<Pose> {
        Some(self.next_pose())
    }
}
