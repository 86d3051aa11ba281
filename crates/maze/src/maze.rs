//! The maze: a free-space polygon whose edges are walls except one exit edge,
//! optional interior walls, the suggested path and the start area.

use crate::geometry::{Point, PreparedSegment, Segment};
use crate::path::SuggestedPath;
use crate::start::{Pose, Rect, START_HEADING_STD_DEG, StartSampler, sample_pose};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Start area width along x (Fig. 12: "width equals to 1").
pub const START_AREA_WIDTH: f64 = 1.0;
/// Start area height along y (Fig. 12: "height equals to 2").
pub const START_AREA_HEIGHT: f64 = 2.0;
/// Tunnel width before the first turn (Fig. 12).
pub const FIRST_TUNNEL_WIDTH: f64 = 5.0;
/// Tunnel width after the first turn (Fig. 12).
pub const TUNNEL_WIDTH: f64 = 2.5;
/// Effective distance of the exit (Fig. 18 caption).
pub const EXIT_EFFECTIVE_DISTANCE: f64 = 55.386;
/// Effective distance of the first turn (Sec. VI-C: "roughly equals to 20").
pub const FIRST_TURN_EFFECTIVE_DISTANCE: f64 = 20.0;
/// Design choice (the paper gives no drawing to scale): length of the return
/// arm, from the second turn to the exit, chosen so the exit sits straight
/// above the start.
pub const RETURN_ARM_LENGTH: f64 = 20.0;
/// Design choice: free space behind the start area before the back wall.
pub const BACK_MARGIN: f64 = 1.0;

/// How far the end of the suggested path may lie from the exit edge.
const PATH_END_TOLERANCE: f64 = 1e-6;

/// Why a maze description was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MazeError {
    /// The suggested path needs at least two points.
    #[error("suggested path has {0} points; at least 2 are needed")]
    PathTooShort(usize),
    /// The free-space boundary needs at least three vertices.
    #[error("boundary has {0} vertices; at least 3 are needed")]
    BoundaryTooSmall(usize),
    /// A coordinate is NaN or infinite.
    #[error("non-finite coordinate in {0}")]
    NonFinite(String),
    /// A segment has zero length.
    #[error("zero-length {0}")]
    DegenerateSegment(String),
    /// The exit edge index is not an edge of the boundary.
    #[error("exit edge {index} out of range for a boundary of {edges} edges")]
    ExitEdgeOutOfRange {
        /// The index given.
        index: usize,
        /// Number of boundary edges.
        edges: usize,
    },
    /// The start area is empty or leaves the free space.
    #[error("start area is empty or not inside the free space")]
    BadStartArea,
    /// The suggested path must start in the start area.
    #[error("suggested path does not start in the start area")]
    PathStartOutsideStartArea,
    /// The suggested path must end on the exit edge.
    #[error("suggested path ends {0} away from the exit edge")]
    PathEndNotOnExit(f64),
}

/// A maze description, checked by [`Maze::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MazeSpec {
    /// Vertices of the free space, a simple polygon (either orientation). Edge
    /// `i` runs from `boundary[i]` to `boundary[(i + 1) % n]`.
    pub boundary: Vec<Point>,
    /// The boundary edge that is the exit (open, not a wall).
    pub exit_edge: usize,
    /// Extra thin walls inside the free space (obstacles). They count for
    /// clearance and collision but not for [`Maze::is_free`].
    pub inner_walls: Vec<Segment>,
    /// The suggested path: starts in the start area, ends on the exit edge.
    pub path: Vec<Point>,
    /// Where robots start.
    pub start_area: Rect,
}

/// A checked maze, ready for queries. Queries never panic; a non-finite query
/// point gets effective distance 0, infinite clearance, and is not free.
#[derive(Debug, Clone, PartialEq)]
pub struct Maze {
    boundary: Vec<Point>,
    walls: Vec<Segment>,
    /// `walls`, prepared for fast queries.
    prepared: Vec<PreparedSegment>,
    exit: Segment,
    path: SuggestedPath,
    start_area: Rect,
}

impl Maze {
    /// Check `spec` and build the maze.
    pub fn new(spec: MazeSpec) -> Result<Self, MazeError> {
        let MazeSpec {
            boundary,
            exit_edge,
            inner_walls,
            path,
            start_area,
        } = spec;
        let n = boundary.len();
        if n < 3 {
            return Err(MazeError::BoundaryTooSmall(n));
        }
        if let Some(i) = boundary.iter().position(|p| !p.is_finite()) {
            return Err(MazeError::NonFinite(format!("boundary vertex {i}")));
        }
        if exit_edge >= n {
            return Err(MazeError::ExitEdgeOutOfRange {
                index: exit_edge,
                edges: n,
            });
        }
        let edge = |i: usize| Segment::new(boundary[i], boundary[(i + 1) % n]);
        if let Some(i) = (0..n).find(|&i| edge(i).length() <= 0.0) {
            return Err(MazeError::DegenerateSegment(format!("boundary edge {i}")));
        }
        for (i, w) in inner_walls.iter().enumerate() {
            if !w.a.is_finite() || !w.b.is_finite() {
                return Err(MazeError::NonFinite(format!("inner wall {i}")));
            }
            if w.length() <= 0.0 {
                return Err(MazeError::DegenerateSegment(format!("inner wall {i}")));
            }
        }
        let exit = edge(exit_edge);
        let mut walls: Vec<Segment> = (0..n).filter(|&i| i != exit_edge).map(edge).collect();
        walls.extend(inner_walls);
        let path = SuggestedPath::new(path)?;
        let prepared = walls.iter().copied().map(PreparedSegment::new).collect();
        let maze = Self {
            boundary,
            walls,
            prepared,
            exit,
            path,
            start_area,
        };
        let a = &maze.start_area;
        // Corners free is enough for the rectangles start areas are in practice
        // (a wall cutting through the middle of the area is not detected).
        let area_ok = a.min.is_finite()
            && a.max.is_finite()
            && a.width() > 0.0
            && a.height() > 0.0
            && a.corners().iter().all(|&c| maze.is_free(c));
        if !area_ok {
            return Err(MazeError::BadStartArea);
        }
        if !a.contains(maze.path.points()[0]) {
            return Err(MazeError::PathStartOutsideStartArea);
        }
        let end = maze.path.points()[maze.path.points().len() - 1];
        let gap = maze.exit.distance_to_point(end);
        if gap > PATH_END_TOLERANCE {
            return Err(MazeError::PathEndNotOnExit(gap));
        }
        Ok(maze)
    }

    /// The spec of the U-shaped maze of Fig. 12 (layout in the crate docs).
    #[must_use]
    pub fn paper_spec() -> MazeSpec {
        let half_first = 0.5 * FIRST_TUNNEL_WIDTH; // 2.5
        let half = 0.5 * TUNNEL_WIDTH; // 1.25
        let turn_x = FIRST_TURN_EFFECTIVE_DISTANCE; // 20: connector centre line
        let rise = EXIT_EFFECTIVE_DISTANCE - FIRST_TURN_EFFECTIVE_DISTANCE - RETURN_ARM_LENGTH; // 15.386
        let exit_x = turn_x - RETURN_ARM_LENGTH; // 0
        let back_x = -0.5 * START_AREA_WIDTH - BACK_MARGIN; // -1.5
        let right_x = turn_x + half; // 21.25
        let inner_x = turn_x - half; // 18.75
        let top_y = rise + half; // 16.636
        let top_low_y = rise - half; // 14.136
        MazeSpec {
            boundary: vec![
                Point::new(back_x, -half_first),  // 0: bottom wall ->
                Point::new(right_x, -half_first), // 1: far wall ->
                Point::new(right_x, top_y),       // 2: top wall ->
                Point::new(exit_x, top_y),        // 3: exit ->
                Point::new(exit_x, top_low_y),    // 4: return arm's lower wall ->
                Point::new(inner_x, top_low_y),   // 5: inner block's side ->
                Point::new(inner_x, half_first),  // 6: first arm's upper wall ->
                Point::new(back_x, half_first),   // 7: back wall -> 0
            ],
            exit_edge: 3,
            inner_walls: Vec::new(),
            path: vec![
                Point::new(0.0, 0.0),
                Point::new(turn_x, 0.0),
                Point::new(turn_x, rise),
                Point::new(exit_x, rise),
            ],
            start_area: Rect::new(
                Point::new(-0.5 * START_AREA_WIDTH, -0.5 * START_AREA_HEIGHT),
                Point::new(0.5 * START_AREA_WIDTH, 0.5 * START_AREA_HEIGHT),
            ),
        }
    }

    /// The U-shaped maze of Fig. 12 (layout in the crate docs).
    #[must_use]
    pub fn paper() -> Self {
        // The spec is constant and covered by the tests, so this cannot fail.
        Self::new(Self::paper_spec()).expect("the Fig. 12 maze spec is valid")
    }

    /// The free-space boundary polygon (walls and the exit edge).
    #[must_use]
    pub fn boundary(&self) -> &[Point] {
        &self.boundary
    }

    /// Every wall: the boundary edges except the exit, then the inner walls.
    #[must_use]
    pub fn walls(&self) -> &[Segment] {
        &self.walls
    }

    /// The exit line.
    #[must_use]
    pub fn exit(&self) -> Segment {
        self.exit
    }

    /// The suggested path.
    #[must_use]
    pub fn path(&self) -> &SuggestedPath {
        &self.path
    }

    /// The start area.
    #[must_use]
    pub fn start_area(&self) -> Rect {
        self.start_area
    }

    /// Effective distance of the exit (the suggested path's length).
    #[must_use]
    pub fn exit_distance(&self) -> f64 {
        self.path.length()
    }

    /// Effective distance of `p`: arc length along the suggested path of the
    /// path's closest point to `p`.
    #[must_use]
    pub fn effective_distance(&self, p: Point) -> f64 {
        self.path.effective_distance(p)
    }

    /// Distance from `p` to the nearest wall (the exit is not a wall);
    /// infinite when there are no walls. Unsigned: use [`Maze::is_free`] to
    /// tell inside from outside.
    #[must_use]
    pub fn clearance(&self, p: Point) -> f64 {
        self.nearest_wall(p).map_or(f64::INFINITY, |(_, d)| d)
    }

    /// Index into [`Maze::walls`] of the wall nearest to `p`, and its distance
    /// (lowest index on ties).
    #[must_use]
    pub fn nearest_wall(&self, p: Point) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, w) in self.prepared.iter().enumerate() {
            let d_sq = w.distance_sq_to_point(p);
            if best.is_none_or(|(_, b)| d_sq < b) {
                best = Some((i, d_sq));
            }
        }
        best.filter(|(_, d_sq)| !d_sq.is_nan())
            .map(|(i, d_sq)| (i, d_sq.sqrt()))
    }

    /// Minimum distance from the segment `a -> b` to any wall (exact
    /// segment-to-segment distance, 0 if it touches or crosses a wall).
    #[must_use]
    pub fn segment_clearance(&self, a: Point, b: Point) -> f64 {
        let s = Segment::new(a, b);
        let mut best = f64::INFINITY;
        for w in &self.walls {
            best = best.min(w.distance_to_segment(&s));
        }
        best
    }

    /// A disc of `radius` at `p` collides: it comes closer than `radius` to a
    /// wall, or touches one (so even a zero radius collides on contact).
    #[must_use]
    pub fn point_collides(&self, p: Point, radius: f64) -> bool {
        collides(self.clearance(p), radius)
    }

    /// A disc of `radius` swept along the straight segment `a -> b` collides
    /// somewhere (true segment-to-segment distance, so a move that jumps over a
    /// wall or grazes a wall corner between its end points is caught).
    #[must_use]
    pub fn segment_collides(&self, a: Point, b: Point, radius: f64) -> bool {
        let s = PreparedSegment::new(Segment::new(a, b));
        // NaN or negative radius: only contact collides.
        let r = if radius > 0.0 { radius } else { 0.0 };
        let r_sq = r * r;
        self.prepared.iter().any(|w| s.within_sq(w, r_sq, r))
    }

    /// The first collision of a disc of `radius` moved along the polyline
    /// through `points`: `Some(0)` if the first point collides, `Some(i)` (i >= 1)
    /// if the piece `points[i-1] -> points[i]` does; `None` if it never does
    /// (also for an empty trajectory). Takes an iterator so a caller can
    /// transform points on the fly without allocating.
    pub fn first_collision<I>(&self, points: I, radius: f64) -> Option<usize>
    where
        I: IntoIterator<Item = Point>,
    {
        let mut prev: Option<Point> = None;
        for (i, p) in points.into_iter().enumerate() {
            let hit = match prev {
                None => self.point_collides(p, radius),
                Some(q) => self.segment_collides(q, p, radius),
            };
            if hit {
                return Some(i);
            }
            prev = Some(p);
        }
        None
    }

    /// A disc of `radius` moved along the polyline through `points` collides.
    pub fn trajectory_collides<I>(&self, points: I, radius: f64) -> bool
    where
        I: IntoIterator<Item = Point>,
    {
        self.first_collision(points, radius).is_some()
    }

    /// `p` lies strictly inside the free-space polygon (points on the boundary,
    /// including the exit line, are not free; inner walls are ignored).
    #[must_use]
    pub fn is_free(&self, p: Point) -> bool {
        if !p.is_finite() {
            return false;
        }
        let n = self.boundary.len();
        let mut inside = false;
        for i in 0..n {
            let a = self.boundary[i];
            let b = self.boundary[(i + 1) % n];
            if Segment::new(a, b).distance_to_point(p) == 0.0 {
                return false;
            }
            // Even-odd rule with a ray towards +x.
            if (a.y > p.y) != (b.y > p.y) {
                let x_cross = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x_cross {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// `p` has reached the exit: its effective distance is at least the exit's.
    #[must_use]
    pub fn reached_exit(&self, p: Point) -> bool {
        self.effective_distance(p) >= self.exit_distance()
    }

    /// The move `a -> b` crosses (or touches) the exit line.
    #[must_use]
    pub fn crosses_exit(&self, a: Point, b: Point) -> bool {
        self.exit.intersects(&Segment::new(a, b))
    }

    /// A start pose: uniform in the start area, heading ~ N(0, 30 deg).
    pub fn sample_start<R: Rng + ?Sized>(&self, rng: &mut R) -> Pose {
        sample_pose(&self.start_area, START_HEADING_STD_DEG.to_radians(), rng)
    }

    /// A reproducible stream of start poses (ChaCha8 seeded with `seed`).
    #[must_use]
    pub fn start_sampler(&self, seed: u64) -> StartSampler {
        StartSampler::new(self.start_area, seed)
    }
}

/// Distance `d` from a disc's centre (or swept centre line) to a wall means a
/// collision for `radius`: closer than the radius, or touching.
fn collides(d: f64, radius: f64) -> bool {
    d <= 0.0 || d < radius
}
