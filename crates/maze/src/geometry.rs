//! Points, segments and the exact distances between them.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Sub};

/// A point (or vector) in the maze plane.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// Horizontal coordinate.
    pub x: f64,
    /// Vertical coordinate.
    pub y: f64,
}

impl Point {
    /// The point `(x, y)`.
    #[must_use]
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Dot product.
    #[must_use]
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// z-component of the cross product (positive when `o` is counter-clockwise of `self`).
    #[must_use]
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// Squared Euclidean norm.
    #[must_use]
    pub fn norm_sq(self) -> f64 {
        self.dot(self)
    }

    /// Euclidean norm.
    #[must_use]
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }

    /// Euclidean distance to `o`.
    #[must_use]
    pub fn distance(self, o: Self) -> f64 {
        (self - o).norm()
    }

    /// Both coordinates finite.
    #[must_use]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// This vector rotated counter-clockwise by `theta` radians.
    #[must_use]
    pub fn rotated(self, theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        self.rotated_sc(s, c)
    }

    /// Rotation with precomputed `sin`/`cos` (for hot loops).
    #[must_use]
    pub fn rotated_sc(self, sin: f64, cos: f64) -> Self {
        Self::new(cos * self.x - sin * self.y, sin * self.x + cos * self.y)
    }
}

impl Add for Point {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
}

impl From<[f64; 2]> for Point {
    fn from([x, y]: [f64; 2]) -> Self {
        Self::new(x, y)
    }
}

impl From<Point> for [f64; 2] {
    fn from(p: Point) -> Self {
        [p.x, p.y]
    }
}

/// A closed line segment from `a` to `b` (a wall, an exit line, a piece of a trajectory).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

/// A wall is a segment the robot must keep its distance from.
pub type Wall = Segment;

impl Segment {
    /// The segment from `a` to `b`.
    #[must_use]
    pub const fn new(a: Point, b: Point) -> Self {
        Self { a, b }
    }

    /// Length of the segment.
    #[must_use]
    pub fn length(&self) -> f64 {
        self.a.distance(self.b)
    }

    /// Parameter `t` in `[0, 1]` of the point of the segment closest to `p`
    /// (`0` for a degenerate segment).
    #[must_use]
    pub fn closest_param(&self, p: Point) -> f64 {
        let d = self.b - self.a;
        let len_sq = d.norm_sq();
        if len_sq > 0.0 {
            ((p - self.a).dot(d) / len_sq).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// The point at parameter `t` (`a` at 0, `b` at 1).
    #[must_use]
    pub fn at(&self, t: f64) -> Point {
        self.a + (self.b - self.a) * t
    }

    /// Distance from `p` to the nearest point of the segment.
    #[must_use]
    pub fn distance_to_point(&self, p: Point) -> f64 {
        self.distance_sq_to_point(p).sqrt()
    }

    /// Squared distance from `p` to the nearest point of the segment (cheaper:
    /// no square root).
    #[must_use]
    pub fn distance_sq_to_point(&self, p: Point) -> f64 {
        (self.at(self.closest_param(p)) - p).norm_sq()
    }

    /// Whether the two closed segments share at least one point
    /// (crossing, touching, or overlapping when collinear).
    #[must_use]
    pub fn intersects(&self, o: &Self) -> bool {
        let d1 = orient(o.a, o.b, self.a);
        let d2 = orient(o.a, o.b, self.b);
        let d3 = orient(self.a, self.b, o.a);
        let d4 = orient(self.a, self.b, o.b);
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        (d1 == 0.0 && on_segment(o, self.a))
            || (d2 == 0.0 && on_segment(o, self.b))
            || (d3 == 0.0 && on_segment(self, o.a))
            || (d4 == 0.0 && on_segment(self, o.b))
    }

    /// Where along this segment (0 at `a`, 1 at `b`) it first meets `o`:
    /// `None` if they do not meet; for collinear overlapping segments, the
    /// first point of the overlap.
    #[must_use]
    pub fn first_meeting(&self, o: &Self) -> Option<f64> {
        if !self.intersects(o) {
            return None;
        }
        let (d, e) = (self.b - self.a, o.b - o.a);
        let denom = d.cross(e);
        if denom == 0.0 {
            // Collinear (they meet): at once if this segment starts on `o`,
            // else at the first end of `o` along it.
            let (len_sq, o_len_sq) = (d.norm_sq(), e.norm_sq());
            let on_o = o_len_sq == 0.0 || (0.0..=1.0).contains(&((self.a - o.a).dot(e) / o_len_sq));
            if len_sq == 0.0 || on_o {
                return Some(0.0);
            }
            let t = |p: Point| (p - self.a).dot(d) / len_sq;
            return [t(o.a), t(o.b)]
                .into_iter()
                .filter(|t| (0.0..=1.0).contains(t))
                .min_by(f64::total_cmp)
                .or(Some(0.0));
        }
        Some(((o.a - self.a).cross(e) / denom).clamp(0.0, 1.0))
    }

    /// Exact minimum distance between two closed segments (0 when they intersect).
    #[must_use]
    pub fn distance_to_segment(&self, o: &Self) -> f64 {
        if self.intersects(o) {
            return 0.0;
        }
        // Disjoint segments: the minimum is attained at an end point of one of them.
        self.distance_sq_to_point(o.a)
            .min(self.distance_sq_to_point(o.b))
            .min(o.distance_sq_to_point(self.a))
            .min(o.distance_sq_to_point(self.b))
            .sqrt()
    }
}

/// A segment with its direction, inverse squared length and bounding box
/// precomputed, for the hot loops (no division per query).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PreparedSegment {
    seg: Segment,
    d: Point,
    /// `1 / |d|^2`, or 0 for a degenerate segment.
    inv_len_sq: f64,
    min: Point,
    max: Point,
}

impl PreparedSegment {
    /// Prepare `seg`.
    #[must_use]
    pub fn new(seg: Segment) -> Self {
        let d = seg.b - seg.a;
        let len_sq = d.norm_sq();
        Self {
            seg,
            d,
            inv_len_sq: if len_sq > 0.0 { 1.0 / len_sq } else { 0.0 },
            min: Point::new(seg.a.x.min(seg.b.x), seg.a.y.min(seg.b.y)),
            max: Point::new(seg.a.x.max(seg.b.x), seg.a.y.max(seg.b.y)),
        }
    }

    /// The plain segment.
    #[must_use]
    pub fn segment(&self) -> Segment {
        self.seg
    }

    /// Parameter in `[0, 1]` of the closest point to `p` (as [`Segment::closest_param`]).
    #[must_use]
    pub fn closest_param(&self, p: Point) -> f64 {
        ((p - self.seg.a).dot(self.d) * self.inv_len_sq).clamp(0.0, 1.0)
    }

    /// Squared distance from `p` to the segment.
    #[must_use]
    pub fn distance_sq_to_point(&self, p: Point) -> f64 {
        (self.seg.a + self.d * self.closest_param(p) - p).norm_sq()
    }

    /// The two segments come closer than `sqrt(limit_sq)` (`r` = that root,
    /// passed in to save it) or touch; the same answer as
    /// `distance_to_segment < r || intersects`, with a bounding-box early exit
    /// and no divisions or square roots.
    #[must_use]
    pub fn within_sq(&self, o: &Self, limit_sq: f64, r: f64) -> bool {
        if self.max.x + r < o.min.x
            || o.max.x + r < self.min.x
            || self.max.y + r < o.min.y
            || o.max.y + r < self.min.y
        {
            return false;
        }
        self.seg.intersects(&o.seg)
            || self.distance_sq_to_point(o.seg.a) < limit_sq
            || self.distance_sq_to_point(o.seg.b) < limit_sq
            || o.distance_sq_to_point(self.seg.a) < limit_sq
            || o.distance_sq_to_point(self.seg.b) < limit_sq
    }
}

/// Twice the signed area of the triangle `(a, b, c)`: positive when `c` is left of `a -> b`.
fn orient(a: Point, b: Point, c: Point) -> f64 {
    (b - a).cross(c - a)
}

/// `p`, known to be collinear with `s`, lies within its bounding box.
fn on_segment(s: &Segment, p: Point) -> bool {
    p.x >= s.a.x.min(s.b.x)
        && p.x <= s.a.x.max(s.b.x)
        && p.y >= s.a.y.min(s.b.y)
        && p.y <= s.a.y.max(s.b.y)
}

/// Wrap an angle in radians into `(-pi, pi]`: the robot's heading in the
/// maze (start poses, and the pose after each move in the world and in the
/// planner's predictions). Non-finite input gives NaN.
///
/// The arithmetic is part of the results (Table II's episodes are computed
/// with it, bit for bit): the angle is reduced into `[0, 2 pi)` first and
/// then shifted down if above pi, so an angle in `[0, pi]` comes back
/// unchanged (even -0), one in `(-pi, 0)` may move by up to half an ulp of
/// 2 pi (-0.1 gives -0.1 + 3.6e-16), and the float just above pi gives the
/// float just above -pi.
///
/// `dynamics::wrap_angle` (yaw changes and arc directions) is the same rule
/// with other rounding (it shifts by pi before reducing); the two cannot be
/// merged without changing results, see the tests pinning both.
#[must_use]
pub fn wrap_angle(theta: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut t = theta.rem_euclid(TAU); // [0, 2 pi)
    if t > PI {
        t -= TAU;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn seg(ax: f64, ay: f64, bx: f64, by: f64) -> Segment {
        Segment::new(Point::new(ax, ay), Point::new(bx, by))
    }

    #[test]
    fn point_segment_distance() {
        let s = seg(0.0, 0.0, 2.0, 0.0);
        assert_abs_diff_eq!(s.distance_to_point(Point::new(1.0, 1.5)), 1.5);
        assert_abs_diff_eq!(s.distance_to_point(Point::new(-3.0, 4.0)), 5.0);
        assert_abs_diff_eq!(s.distance_to_point(Point::new(5.0, -4.0)), 5.0);
        let d = seg(1.0, 1.0, 1.0, 1.0);
        assert_abs_diff_eq!(d.distance_to_point(Point::new(4.0, 5.0)), 5.0);
    }

    #[test]
    fn segment_segment_distance() {
        // Crossing.
        assert_eq!(
            seg(0.0, 0.0, 2.0, 2.0).distance_to_segment(&seg(0.0, 2.0, 2.0, 0.0)),
            0.0
        );
        // T-touch.
        assert_eq!(
            seg(0.0, 0.0, 2.0, 0.0).distance_to_segment(&seg(1.0, 0.0, 1.0, 3.0)),
            0.0
        );
        // Parallel, offset.
        assert_abs_diff_eq!(
            seg(0.0, 0.0, 2.0, 0.0).distance_to_segment(&seg(0.5, 1.0, 1.5, 1.0)),
            1.0
        );
        // Collinear, apart.
        assert_abs_diff_eq!(
            seg(0.0, 0.0, 1.0, 0.0).distance_to_segment(&seg(3.0, 0.0, 4.0, 0.0)),
            2.0
        );
        // Collinear, overlapping.
        assert_eq!(
            seg(0.0, 0.0, 2.0, 0.0).distance_to_segment(&seg(1.0, 0.0, 4.0, 0.0)),
            0.0
        );
        // A long segment sweeping past the end of another: the minimum is in the
        // middle of the long one, where no end point of it is near.
        let wall = seg(0.0, 0.0, 0.0, 5.0);
        let pass = seg(-10.0, 5.3 + 10.0, 10.0, 5.3 - 10.0);
        let expect = 0.3 / 2f64.sqrt();
        assert_abs_diff_eq!(wall.distance_to_segment(&pass), expect, epsilon = 1e-12);
        assert_abs_diff_eq!(pass.distance_to_segment(&wall), expect, epsilon = 1e-12);
    }

    #[test]
    fn fast_collision_test_agrees_with_exact_distance() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let pt = |rng: &mut rand_chacha::ChaCha8Rng| {
            // A coarse grid makes touching, collinear and axis-aligned cases common.
            let g = |rng: &mut rand_chacha::ChaCha8Rng| f64::from(rng.random_range(-8..=8)) * 0.25;
            Point::new(g(rng), g(rng))
        };
        for _ in 0..20_000 {
            let s = Segment::new(pt(&mut rng), pt(&mut rng));
            let o = Segment::new(pt(&mut rng), pt(&mut rng));
            let r: f64 = [0.0, 0.41, 0.5, 1.0][rng.random_range(0..4)];
            let d = s.distance_to_segment(&o);
            let exact = d <= 0.0 || d < r;
            let fast = PreparedSegment::new(s).within_sq(&PreparedSegment::new(o), r * r, r);
            // Only a hair's breadth from the boundary may the two disagree.
            if (d - r).abs() > 1e-9 {
                assert_eq!(fast, exact, "{s:?} {o:?} r {r} d {d}");
            }
        }
    }

    /// The exact values at the ends of the interval and the rounding inside it,
    /// bit for bit: every heading in the maze goes through this arithmetic, so
    /// a change here changes results. (`dynamics::wrap_angle` rounds
    /// differently; its own test pins its values.)
    #[test]
    fn wrap_angle_is_bit_exact_at_the_ends_and_inside() {
        use std::f64::consts::PI;
        let bits = |x: f64| wrap_angle(x).to_bits();
        // The ends: -pi maps to pi, pi stays; just outside pi lands just
        // inside -pi, and just outside -pi lands just inside pi.
        assert_eq!(bits(PI), PI.to_bits());
        assert_eq!(bits(-PI), PI.to_bits());
        assert_eq!(bits(PI.next_up()), (-PI).next_up().to_bits());
        assert_eq!(bits((-PI).next_down()), PI.next_down().to_bits());
        assert_eq!(bits(PI.next_down()), PI.next_down().to_bits());
        assert_eq!(bits(3.0 * PI), PI.to_bits());
        assert_eq!(bits(-3.0 * PI), PI.to_bits());
        // Zero and tiny angles: both zeros and positive ones stay, negative
        // ones are absorbed by the turn added to them.
        assert_eq!(bits(0.0), 0.0f64.to_bits());
        assert_eq!(bits(-0.0), (-0.0f64).to_bits());
        assert_eq!(bits(1e-20), 1e-20f64.to_bits());
        assert_eq!(bits(-1e-20), 0.0f64.to_bits());
        // Inside the interval: [0, pi] is untouched, (-pi, 0) may round.
        assert_eq!(wrap_angle(0.1), 0.1);
        assert_eq!(wrap_angle(-0.1), -0.099_999_999_999_999_64);
        assert_eq!(wrap_angle(1.0), 1.0);
        assert_eq!(wrap_angle(-3.0), -3.0);
        // Whole turns away.
        assert_eq!(wrap_angle(0.1 + 2.0 * PI), 0.099_999_999_999_999_64);
        assert_eq!(wrap_angle(-0.5 - 4.0 * PI), -0.5);
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
        assert!(wrap_angle(f64::NEG_INFINITY).is_nan());
    }

    #[test]
    fn rotation_and_wrap() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let r = Point::new(1.0, 0.0).rotated(FRAC_PI_2);
        assert_abs_diff_eq!(r.x, 0.0, epsilon = 1e-15);
        assert_abs_diff_eq!(r.y, 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_angle(-PI), PI, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_angle(-0.5), -0.5, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_angle(7.0), 7.0 - 2.0 * PI, epsilon = 1e-12);
    }

    #[test]
    fn a_crossing_is_found_where_it_is() {
        let s = Segment::new(Point::new(0.0, 0.0), Point::new(4.0, 0.0));
        let across = Segment::new(Point::new(1.0, -1.0), Point::new(1.0, 1.0));
        assert!((s.first_meeting(&across).unwrap() - 0.25).abs() < 1e-12);
        let apart = Segment::new(Point::new(5.0, -1.0), Point::new(5.0, 1.0));
        assert_eq!(s.first_meeting(&apart), None);
        let along = Segment::new(Point::new(2.0, 0.0), Point::new(6.0, 0.0));
        assert!((s.first_meeting(&along).unwrap() - 0.5).abs() < 1e-12);
        // Starting inside the other: they meet at once.
        let inside = Segment::new(Point::new(3.0, 0.0), Point::new(8.0, 0.0));
        assert_eq!(inside.first_meeting(&along), Some(0.0));
    }
}
