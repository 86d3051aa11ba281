//! The observed-outcome step, as the planner sees it: the maze's rule for
//! placing a motion ([`maze::Maze::place_motion`]) with the planner's radius.

use crate::planner::{PlanError, Planner};
use maze::{MotionError, Pose};
pub use maze::{Observation, Outcome};

impl Planner {
    /// Apply an observed outcome at `pose` with this planner's robot radius
    /// (see [`maze::Maze::place_motion`]).
    pub fn observe(&self, pose: Pose, obs: &Observation<'_>) -> Result<Outcome, PlanError> {
        self.maze()
            .place_motion(pose, obs, self.config().robot_radius)
            .map_err(|e| match e {
                MotionError::BadPose(p) => PlanError::BadPose(p),
                MotionError::BadObservation => PlanError::BadObservation,
            })
    }
}
