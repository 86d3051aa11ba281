//! A candidate body model for speed (issue 11): the same Ant as [`crate::ant`]
//! but with its nine bodies free and the eight hinges as rapier impulse
//! joints (constraints solved with the contacts) instead of one multibody
//! in reduced coordinates, whose mass matrix dominates a step.
//!
//! What it cannot carry over: rapier's impulse joints have no armature (the
//! reflected rotor inertia the calibrated multibody puts on every hinge), and
//! no joint damping, which is folded into the motors' damping here. It is
//! therefore not the calibrated robot; `examples/calibrate.rs` measures how
//! far its statistics are from it (`model=jointed`).

use rapier3d::prelude::*;

use crate::ant::{JOINT_DAMPING, MOTORS, Parts, insert_parts, joint_centre};

/// Handles of the jointed Ant inside a [`PhysicsWorld`].
#[derive(Clone, Debug)]
pub struct JointedAnt {
    /// The torso.
    pub torso: RigidBodyHandle,
    /// The torso sphere collider.
    pub torso_collider: ColliderHandle,
    /// The ground collider.
    pub ground_collider: ColliderHandle,
    /// Every motorised hinge, leg-major (hip, knee), as in the genes.
    pub joints: [ImpulseJointHandle; MOTORS],
    /// The (parent, child) bodies of every hinge.
    pub bodies: [(RigidBodyHandle, RigidBodyHandle); MOTORS],
}

/// Builds the ground and the jointed Ant at the multibody's reset pose.
pub fn build(world: &mut PhysicsWorld, friction: f64) -> JointedAnt {
    let Parts {
        torso,
        torso_collider,
        ground_collider,
        hinges,
    } = insert_parts(world, friction, joint_centre(1) as f32);
    let bodies: Vec<_> = hinges.iter().map(|(p, c, _)| (*p, *c)).collect();
    let joints: Vec<_> = hinges
        .into_iter()
        .map(|(parent, child, hinge)| world.insert_impulse_joint(parent, child, hinge))
        .collect();
    JointedAnt {
        torso,
        torso_collider,
        ground_collider,
        joints: joints.try_into().expect("two hinges per leg"),
        bodies: bodies.try_into().expect("two hinges per leg"),
    }
}

impl JointedAnt {
    /// Hinge `motor`'s angle (rad, the joint's convention) and rate (rad/s).
    pub fn hinge(&self, world: &PhysicsWorld, motor: usize) -> (f64, f64) {
        let joint = &world
            .impulse_joints
            .get(self.joints[motor])
            .expect("hinge")
            .data;
        let (b1, b2) = self.bodies[motor];
        let (r1, r2) = (world.bodies[b1].rotation(), world.bodies[b2].rotation());
        let frame1 = *r1 * joint.local_frame1.rotation;
        let frame2 = *r2 * joint.local_frame2.rotation;
        let relative = frame1.inverse() * frame2;
        // The frames' x axis is the hinge axis: the relative rotation's
        // angle about it (the joint's own convention).
        let half = if frame1.dot(frame2) < 0.0 {
            -relative.x
        } else {
            relative.x
        };
        let angle = 2.0 * half.clamp(-1.0, 1.0).asin();
        let axis = frame1 * Vector::X;
        let rate = (world.bodies[b2].angvel() - world.bodies[b1].angvel()).dot(axis);
        (f64::from(angle), f64::from(rate))
    }

    /// Sets hinge `motor`'s PD motor (Eq. 54), with the hinge's own viscous
    /// damping folded into the motor.
    pub fn set_motor(&self, world: &mut PhysicsWorld, motor: usize, pd: &HingeMotor) {
        // kd (rate - v) - c v = (kd + c) (rate kd / (kd + c) - v).
        let damping = pd.kd + JOINT_DAMPING;
        let joint = world
            .impulse_joints
            .get_mut(self.joints[motor], false)
            .expect("hinge");
        joint
            .data
            .set_motor(
                JointAxis::AngX,
                pd.target as f32,
                (pd.rate * pd.kd / damping) as f32,
                pd.kp as f32,
                damping as f32,
            )
            .set_motor_max_force(JointAxis::AngX, pd.max_torque as f32);
    }
}

/// One hinge's PD motor for a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HingeMotor {
    /// Target angle, rad.
    pub target: f64,
    /// Target rate, rad/s.
    pub rate: f64,
    /// Stiffness, N m per rad.
    pub kp: f64,
    /// Damping, N m per rad/s.
    pub kd: f64,
    /// Torque limit, N m.
    pub max_torque: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hinges_read_the_reset_pose() {
        let mut world = PhysicsWorld::new();
        let ant = build(&mut world, 1.0);
        for motor in 0..MOTORS {
            let (angle, rate) = ant.hinge(&world, motor);
            let expected = if motor % 2 == 1 { joint_centre(1) } else { 0.0 };
            assert!((angle - expected).abs() < 1e-5, "motor {motor}: {angle}");
            assert_eq!(rate, 0.0);
        }
    }
}
