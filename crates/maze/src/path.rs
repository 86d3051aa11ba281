//! The suggested path and effective distance (Fig. 18: "the projection on the
//! suggested path, which is the distance on the path that is closest to the
//! robot's current position").

use crate::MazeError;
use crate::geometry::{Point, PreparedSegment, Segment};

/// A polyline through the maze from the start to the exit. Progress is measured
/// as arc length along it.
#[derive(Debug, Clone, PartialEq)]
pub struct SuggestedPath {
    points: Vec<Point>,
    /// `cumulative[i]` = arc length from `points[0]` to `points[i]`.
    cumulative: Vec<f64>,
    /// The segments, prepared for fast projection.
    prepared: Vec<PreparedSegment>,
}

/// Where a position projects onto the suggested path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the closest path point (the effective distance).
    pub arc_length: f64,
    /// The closest point of the path.
    pub point: Point,
    /// Distance from the position to that point.
    pub distance: f64,
    /// Index of the path segment holding it (`points[i] -> points[i + 1]`).
    pub segment: usize,
}

impl SuggestedPath {
    /// A path through `points` (at least two; finite; consecutive points distinct).
    pub fn new(points: Vec<Point>) -> Result<Self, MazeError> {
        if points.len() < 2 {
            return Err(MazeError::PathTooShort(points.len()));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(MazeError::NonFinite(format!("path point {i}")));
        }
        let mut cumulative = Vec::with_capacity(points.len());
        cumulative.push(0.0);
        for (i, w) in points.windows(2).enumerate() {
            let len = w[0].distance(w[1]);
            if len <= 0.0 {
                return Err(MazeError::DegenerateSegment(format!("path segment {i}")));
            }
            cumulative.push(cumulative[i] + len);
        }
        let prepared = points
            .windows(2)
            .map(|w| PreparedSegment::new(Segment::new(w[0], w[1])))
            .collect();
        Ok(Self {
            points,
            cumulative,
            prepared,
        })
    }

    /// The polyline's vertices.
    #[must_use]
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Total arc length (the effective distance of the path's end).
    #[must_use]
    pub fn length(&self) -> f64 {
        self.cumulative[self.cumulative.len() - 1]
    }

    /// Arc length from the start to vertex `i` (`None` past the end).
    #[must_use]
    pub fn arc_length_at_vertex(&self, i: usize) -> Option<f64> {
        self.cumulative.get(i).copied()
    }

    /// Segments of the path in order.
    pub fn segments(&self) -> impl Iterator<Item = Segment> + '_ {
        self.points.windows(2).map(|w| Segment::new(w[0], w[1]))
    }

    /// The path point at arc length `s` (clamped to `[0, length]`).
    #[must_use]
    pub fn point_at(&self, s: f64) -> Point {
        let s = if s.is_nan() {
            0.0
        } else {
            s.clamp(0.0, self.length())
        };
        // First vertex whose cumulative length is >= s.
        let i = self.cumulative.partition_point(|&c| c < s).max(1);
        let seg = Segment::new(self.points[i - 1], self.points[i]);
        let len = self.cumulative[i] - self.cumulative[i - 1];
        seg.at((s - self.cumulative[i - 1]) / len)
    }

    /// Closest point of the path to `p`. Ties between equally close points go to
    /// the smallest arc length, so the result is deterministic.
    #[must_use]
    pub fn project(&self, p: Point) -> Projection {
        let mut best = Projection {
            arc_length: 0.0,
            point: self.points[0],
            distance: f64::INFINITY,
            segment: 0,
        };
        let mut best_sq = f64::INFINITY;
        for (i, seg) in self.prepared.iter().enumerate() {
            let t = seg.closest_param(p);
            let q = seg.segment().at(t);
            let d_sq = (q - p).norm_sq();
            if d_sq < best_sq {
                best_sq = d_sq;
                let len = self.cumulative[i + 1] - self.cumulative[i];
                best = Projection {
                    arc_length: self.cumulative[i] + t * len,
                    point: q,
                    distance: 0.0,
                    segment: i,
                };
            }
        }
        best.distance = best_sq.sqrt();
        best
    }

    /// Effective distance of `p`: arc length of the path's closest point to it.
    #[must_use]
    pub fn effective_distance(&self, p: Point) -> f64 {
        self.project(p).arc_length
    }
}
