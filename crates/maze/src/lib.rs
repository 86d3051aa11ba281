//! 2-D maze geometry for the navigation experiment of the paper (Sec. V-E,
//! Fig. 12, Sec. VI-C): walls as line segments, the suggested path and the
//! *effective distance* along it, clearance to the nearest wall, exact
//! collision tests for a disc moved along a segment or a polyline, the exit
//! test, the free-space test, and a seeded sampler of start poses.
//!
//! This crate knows geometry only. It must not know robots, gaits, repertoires,
//! Gaussian processes or IPC: a "robot" here is a disc whose radius the caller
//! passes in (the planner owns the paper's 0.41), and a pose is just
//! `(x, y, theta)`.
//!
//! # The maze of Fig. 12
//!
//! The paper gives no drawing to scale, only: a start area 1 wide and 2 high, a
//! tunnel 5 wide up to the first turn and 2.5 wide after it, the first turn at
//! effective distance "roughly 20" and the exit at effective distance 55.386.
//! [`Maze::paper`] is a U lying on its side, designed to those numbers
//! (not to scale below; `S` = start area, `E` = exit line, `=` = the
//! suggested path along the corridor centres, `#` = solid):
//!
//! ```text
//! y = 16.636      +---------------------------------------------+
//!                 E                                             |
//! y = 15.386      E P3 <================================= P2    |  return arm, 2.5 wide
//!                 E                                        ^    |
//! y = 14.136      +-----------------------------------+    |    |
//!                  ###################################|    |    |
//!                  #### solid (outside the maze) #####|    |    |  connector, 2.5 wide
//!                  ###################################|    |    |
//! y =  2.5    +---------------------------------------+    |    |
//!             | +---+                                      |    |
//! y =  0      | | S |===================================> P1    |  first arm, 5 wide
//!             | +---+                                           |
//! y = -2.5    +-------------------------------------------------+
//! x =      -1.5   0                               18.75   20   21.25
//! ```
//!
//! `P0 = (0, 0)` is the centre of `S`; the path runs `P0 -> P1 -> P2 -> P3`.
//!
//! Coordinates (all in the paper's length unit):
//!
//! | what | value |
//! |---|---|
//! | start area `S` | `[-0.5, 0.5] x [-1, 1]` (1 x 2, centred on the origin) |
//! | first arm (5 wide) | `x in [-1.5, 21.25]`, `y in [-2.5, 2.5]` |
//! | connector (2.5 wide) | `x in [18.75, 21.25]`, `y in [2.5, 16.636]` |
//! | return arm (2.5 wide) | `x in [0, 21.25]`, `y in [14.136, 16.636]` |
//! | exit line `E` | `x = 0`, `y in [14.136, 16.636]` |
//! | suggested path | `(0, 0) -> (20, 0) -> (20, 15.386) -> (0, 15.386)` |
//! | effective distance | first turn 20, second turn 35.386, exit 55.386 |
//!
//! The free space is the polygon `(-1.5, -2.5)`, `(21.25, -2.5)`,
//! `(21.25, 16.636)`, `(0, 16.636)`, `(0, 14.136)`, `(18.75, 14.136)`,
//! `(18.75, 2.5)`, `(-1.5, 2.5)`; every edge is a wall except
//! `(0, 16.636) -> (0, 14.136)`, the exit. The solid block between the arms is
//! 11.636 thick, so every free point is nearest to the path piece of its own
//! corridor and effective distance never jumps between the arms. The design
//! choices (return arm 20 long so the exit is straight above the start, 1 of
//! free space behind the start area) are named constants in this crate.
//!
//! # Example
//!
//! ```
//! use maze::{Maze, Point};
//! let m = Maze::paper();
//! assert!((m.exit_distance() - 55.386).abs() < 1e-9);
//! assert!((m.effective_distance(Point::new(7.0, 1.0)) - 7.0).abs() < 1e-12);
//! assert!((m.clearance(Point::new(7.0, 1.0)) - 1.5).abs() < 1e-12);
//! // A disc of radius 0.41 moved to 0.2 from the upper wall of the first arm.
//! assert!(m.segment_collides(Point::new(10.0, 0.0), Point::new(10.0, 2.3), 0.41));
//! let start = m.start_sampler(42).next_pose();
//! assert!(m.start_area().contains(start.position()));
//! ```
//!
//! # Conventions
//!
//! - Effective distance = arc length of the suggested path's closest point
//!   (ties to the smaller arc length). It is 0 anywhere behind the path start
//!   and the exit's value anywhere past the exit.
//! - Clearance = unsigned distance to the nearest wall (the exit line is not a
//!   wall).
//! - A disc of radius `r` collides when its centre comes *closer than* `r` to a
//!   wall (Sec. V-E: "smaller than this value"), or touches it. Moves are tested
//!   with the exact segment-to-segment distance, never by sampling.
//! - Angles are radians, counter-clockwise from +x.

mod geometry;
mod maze;
mod motion;
mod path;
mod start;

pub use geometry::{Point, Segment, Wall, wrap_angle};
pub use maze::{
    BACK_MARGIN, EXIT_EFFECTIVE_DISTANCE, FIRST_TUNNEL_WIDTH, FIRST_TURN_EFFECTIVE_DISTANCE, Maze,
    MazeError, MazeSpec, RETURN_ARM_LENGTH, START_AREA_HEIGHT, START_AREA_WIDTH, TUNNEL_WIDTH,
};
pub use motion::{MotionError, Observation, Outcome};

/// The robot radius of the paper's maze experiment (Sec. V-E): closer than
/// this to a wall is a collision. The maze itself takes the radius as an
/// argument; this is the value both the world and the planner use.
pub const PAPER_ROBOT_RADIUS: f64 = 0.41;
pub use path::{Projection, SuggestedPath};
pub use start::{Pose, Rect, START_HEADING_STD_DEG, StartSampler, sample_pose, standard_normal};
