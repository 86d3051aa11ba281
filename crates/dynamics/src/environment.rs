//! The environment a gait ran in, as the offline artifacts record it.
//!
//! Plain numbers, so that the basis and prior artifacts can say where each
//! outcome came from without this crate knowing the simulator (the robot
//! crate turns a label into a simulated environment).

use std::fmt;

use serde::{Deserialize, Serialize};

/// Damage, friction and torque scale of one environment (Sec. V-A to V-D).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvironmentLabel {
    /// The damaged leg, 1 to 4, or `None` for an intact robot.
    pub damaged_leg: Option<u8>,
    /// Ground friction coefficient.
    pub friction: f64,
    /// Motor torque scale (a payload lowers it).
    pub torque_scale: f64,
}

impl fmt::Display for EnvironmentLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.damaged_leg {
            None => write!(f, "intact")?,
            Some(leg) => write!(f, "leg {leg}")?,
        }
        write!(
            f,
            ", friction {:.3}, torque {:.3}",
            self.friction, self.torque_scale
        )
    }
}
