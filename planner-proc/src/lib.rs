//! The planner process's logic: choose the next gait from a prediction table
//! and the robot state, by the dynamic-window-like objective of Sec. V-E, and
//! apply the observed outcome of the executed gait.
//!
//! Each control step, for every gait `i` with predicted displacement
//! `(dx, dy)` in the robot frame, the predicted next position is
//! `ŝ' = s + R(theta) (dx, dy)` (Eq. 57), scored by (Eq. 56)
//!
//! ```text
//! G(s, ŝ') = heading(ŝ') - penalty(clearance(ŝ')) - k * collision(s, ŝ')
//! ```
//!
//! with heading = effective distance along the maze's suggested path,
//! penalty = `0.162 / (x - 0.23)^2` (Eq. 59, made total below its pole, see
//! [`Penalty`]), collision = 1 if the straight move `s -> ŝ'` comes within the
//! robot radius 0.41 of a wall, and `k = 100`. [`Planner::choose_along_arcs`]
//! tests instead the arc with each gait's predicted turn (see [`arc`]): the
//! Ant's gaits curve too much for the chord to stand in for the path. The best
//! gait wins, ties to the lowest index. [`PlannerConfig::risk`] takes the
//! collision term in expectation over the table's variances instead
//! ([`risk`]: the paper's Sec. VI-C next step). [`Planner::choose`] is allocation-free
//! and cheap next to a gait execution even for the paper's 753 gaits (timed by
//! `cargo run --release -p planner-proc --example choose_bench`; figures in
//! `docs/measurements.md`).
//!
//! ```
//! use planner_proc::{Maze, Observation, Planner, PlannerConfig, Pose};
//! let planner = Planner::new(Maze::paper(), PlannerConfig::default())?;
//! let pose = Pose::new(0.0, 0.0, 0.0);
//! // Predicted (dx, dy) per gait, robot frame; a NaN entry is skipped.
//! let table = [[1.0, 0.0], [2.0, 0.1], [f64::NAN, 0.0]];
//! let choice = planner.choose(pose, &table)?;
//! assert_eq!((choice.gait, choice.skipped), (1, 1));
//! // After executing it, place what was observed in the maze.
//! let obs = Observation { displacement: [1.8, 0.2], yaw_change: 0.05, trajectory: &[] };
//! let outcome = planner.observe(pose, &obs)?;
//! assert!(!outcome.collided());
//! let next_pose = outcome.pose();
//! # let _ = next_pose;
//! # Ok::<(), planner_proc::PlanError>(())
//! ```
//!
//! This crate must not know Gaussian processes or how predictions are made, or
//! the simulator: the planner reads nothing but a `&[[f64; 2]]` table and a
//! [`Pose`], and the maze geometry comes from the `maze` crate. The process
//! is [`PlannerNode`], plain state fed the messages' plain values; only
//! [`serve`], the thin pump between it and iceoryx2, knows IPC (through
//! `ipc-ports`).

pub mod arc;
pub mod cli;
mod collisions;
pub mod node;
mod outcome;
mod penalty;
mod planner;
pub mod risk;
pub mod serve;

pub use cli::PlannerKind;
pub use collisions::KnownCollisions;
pub use node::{Decision, PlannerNode, TableTaken};

pub use maze::{Maze, Point, Pose};
pub use outcome::{Observation, Outcome};
pub use penalty::{PENALTY_KNEE, PENALTY_OFFSET, PENALTY_SCALE, Penalty};
pub use planner::{
    COLLISION_WEIGHT, Choice, Evaluation, Hints, MAX_PREDICTION_NORM, PlanError, Planner,
    PlannerConfig,
};
