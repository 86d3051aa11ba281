//! What the robot has seen collide from where it stands.

/// The gaits seen to collide from the current pose: a collision sends the
/// robot back to where it was (Sec. V-E), so the pose is the same until a
/// move succeeds, and trying one of these again would only collide again.
/// Both the in-process experiment and the planner process keep one, so they
/// choose alike.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KnownCollisions {
    gaits: Vec<usize>,
}

impl KnownCollisions {
    /// Nothing known (a new episode, or the robot moved).
    pub fn new() -> Self {
        Self::default()
    }

    /// The robot executed `gait`: if it collided, the robot is back where it
    /// was and the gait is known to collide from here; if not, the robot
    /// moved and nothing is known of the new pose.
    pub fn observe(&mut self, gait: usize, collided: bool) {
        if collided {
            if !self.gaits.contains(&gait) {
                self.gaits.push(gait);
            }
        } else {
            self.gaits.clear();
        }
    }

    /// Forgets everything (a new episode).
    pub fn clear(&mut self) {
        self.gaits.clear();
    }

    /// The gaits known to collide from the current pose.
    pub fn gaits(&self) -> &[usize] {
        &self.gaits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_collision_is_remembered_until_the_robot_moves() {
        let mut known = KnownCollisions::new();
        known.observe(3, true);
        known.observe(5, true);
        known.observe(3, true);
        assert_eq!(known.gaits(), &[3, 5]);
        known.observe(7, false);
        assert!(known.gaits().is_empty());
        known.observe(2, true);
        known.clear();
        assert!(known.gaits().is_empty());
    }
}
