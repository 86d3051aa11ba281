//! The observed-outcome step: place an executed gait's observed motion in the
//! maze and decide whether the robot moved or collided (Sec. V-E).

use crate::planner::{PlanError, Planner};
use maze::{Point, Pose, wrap_angle};

/// What the robot observed after executing a gait, in the robot frame at the
/// start of the execution (x forward, y left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation<'a> {
    /// Final displacement `(dx, dy)`.
    pub displacement: [f64; 2],
    /// Heading change over the execution, radians (counter-clockwise).
    pub yaw_change: f64,
    /// Positions sampled along the way (may be empty); the start (origin) and
    /// the final displacement are added by the step itself.
    pub trajectory: &'a [[f64; 2]],
}

/// The result of one executed step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// No collision: the robot is at its new pose.
    Moved {
        /// New pose: position `s + R(theta) d`, heading `theta + yaw_change`
        /// wrapped into `(-pi, pi]`.
        pose: Pose,
        /// The motion crossed the exit line or ended at or past the exit.
        reached_exit: bool,
    },
    /// The motion came within the robot radius of a wall: the robot goes back
    /// to its previous pose (which costs another step; the outcome is still
    /// observed, so the learner gets it).
    Collided {
        /// The previous pose, where the robot is returned to.
        pose: Pose,
        /// Where the observed motion would have ended, in the maze frame.
        attempted: Point,
        /// The first colliding piece of the polyline origin -> trajectory ->
        /// displacement (0 = already at the start, `i` = piece ending at point `i`).
        piece: usize,
    },
}

impl Outcome {
    /// The robot's pose after the step.
    #[must_use]
    pub fn pose(&self) -> Pose {
        match *self {
            Self::Moved { pose, .. } | Self::Collided { pose, .. } => pose,
        }
    }

    /// The step was a collision.
    #[must_use]
    pub fn collided(&self) -> bool {
        matches!(self, Self::Collided { .. })
    }

    /// The robot is through the exit.
    #[must_use]
    pub fn reached_exit(&self) -> bool {
        matches!(
            self,
            Self::Moved {
                reached_exit: true,
                ..
            }
        )
    }
}

/// The polyline start -> trajectory -> final displacement, in the maze frame.
fn world_points<'a>(
    pose: Pose,
    sin: f64,
    cos: f64,
    obs: &'a Observation<'a>,
) -> impl Iterator<Item = Point> + 'a {
    let s = pose.position();
    std::iter::once(Point::new(0.0, 0.0))
        .chain(obs.trajectory.iter().map(|&p| Point::from(p)))
        .chain(std::iter::once(Point::from(obs.displacement)))
        .map(move |p| s + p.rotated_sc(sin, cos))
}

impl Planner {
    /// Apply an observed outcome at `pose`: rotate and translate the observed
    /// motion into the maze (Eq. 57), test the whole polyline (exact segment
    /// distances) against the walls with the robot radius, and return the new
    /// pose or the collision. A collision anywhere on the motion counts, even
    /// after crossing the exit line. Allocation-free.
    pub fn observe(&self, pose: Pose, obs: &Observation<'_>) -> Result<Outcome, PlanError> {
        if !pose.is_finite() {
            return Err(PlanError::BadPose(pose));
        }
        let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
        if !finite(&obs.displacement)
            || !obs.yaw_change.is_finite()
            || !obs.trajectory.iter().all(finite)
        {
            return Err(PlanError::BadObservation);
        }
        let (sin, cos) = pose.theta.sin_cos();
        let end = pose.position() + Point::from(obs.displacement).rotated_sc(sin, cos);
        let maze = self.maze();
        let radius = self.config().robot_radius;
        if let Some(piece) = maze.first_collision(world_points(pose, sin, cos, obs), radius) {
            return Ok(Outcome::Collided {
                pose,
                attempted: end,
                piece,
            });
        }
        let mut crossed = false;
        let mut prev: Option<Point> = None;
        for p in world_points(pose, sin, cos, obs) {
            if let Some(q) = prev {
                crossed |= maze.crosses_exit(q, p);
            }
            prev = Some(p);
        }
        Ok(Outcome::Moved {
            pose: Pose::new(end.x, end.y, wrap_angle(pose.theta + obs.yaw_change)),
            reached_exit: crossed || maze.reached_exit(end),
        })
    }
}
