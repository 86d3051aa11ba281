//! Placing an executed motion in the maze: where the robot ends up, or
//! whether it hit a wall on the way (Sec. V-E). This is the world's rule, so
//! both the planner (to reason) and the simulator side (to decide) use it.

use crate::geometry::{Point, wrap_angle};
use crate::maze::Maze;
use crate::start::Pose;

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

/// Why a motion cannot be placed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// The pose has a NaN or infinite component.
    #[error("robot pose is not finite: {0:?}")]
    BadPose(Pose),
    /// The observed motion has a NaN or infinite value.
    #[error("observed motion is not finite")]
    BadObservation,
}

impl Maze {
    /// Places the observed motion `obs`, made from `pose`, in the maze:
    /// rotate and translate it into the maze (Eq. 57), test the whole polyline
    /// start -> trajectory -> final displacement (exact segment distances)
    /// against the walls with `radius`, and return the new pose or the
    /// collision. A collision anywhere on the motion counts, even after
    /// crossing the exit line. Allocation-free.
    pub fn place_motion(
        &self,
        pose: Pose,
        obs: &Observation<'_>,
        radius: f64,
    ) -> Result<Outcome, MotionError> {
        if !pose.is_finite() {
            return Err(MotionError::BadPose(pose));
        }
        let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
        if !finite(&obs.displacement)
            || !obs.yaw_change.is_finite()
            || !obs.trajectory.iter().all(finite)
        {
            return Err(MotionError::BadObservation);
        }
        let (sin, cos) = pose.theta.sin_cos();
        let end = pose.position() + Point::from(obs.displacement).rotated_sc(sin, cos);
        if let Some(piece) = self.first_collision(world_points(pose, sin, cos, obs), radius) {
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
                crossed |= self.crosses_exit(q, p);
            }
            prev = Some(p);
        }
        Ok(Outcome::Moved {
            pose: Pose::new(end.x, end.y, wrap_angle(pose.theta + obs.yaw_change)),
            reached_exit: crossed || self.reached_exit(end),
        })
    }
}
