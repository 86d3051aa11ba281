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

use crate::ant::{
    AUX_LENGTH, DENSITY, JOINT_DAMPING, LEG_DIRECTIONS, LIMB_RADIUS, MOTORS, SHIN_LENGTH,
    THIGH_LENGTH, TORSO_RADIUS, joint_centre, joint_range, reset_height,
};

/// Collision groups, as the multibody's.
const ROBOT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;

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
    let r = LIMB_RADIUS as f32;
    let robot = InteractionGroups::new(ROBOT_GROUP, GROUND_GROUP, InteractionTestMode::And);
    let limb = |a: Vector, b: Vector| {
        ColliderBuilder::capsule_from_endpoints(a, b, r)
            .density(DENSITY as f32)
            .friction(1.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .restitution(0.0)
            .collision_groups(robot)
    };
    let ground_body = world.insert_body(RigidBodyBuilder::fixed());
    let ground_collider = world.insert_collider(
        ColliderBuilder::new(SharedShape::halfspace(Vector::Z))
            .friction(friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(InteractionGroups::new(
                GROUND_GROUP,
                ROBOT_GROUP,
                InteractionTestMode::And,
            )),
        Some(ground_body),
    );
    let h = reset_height() as f32;
    let (torso, torso_collider) = world.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::new(0.0, 0.0, h))
            .can_sleep(false),
        ColliderBuilder::ball(TORSO_RADIUS as f32)
            .density(DENSITY as f32)
            .friction(1.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(robot),
    );
    let mut joints = Vec::with_capacity(MOTORS);
    let mut bodies = Vec::with_capacity(MOTORS);
    let flexion = joint_centre(1) as f32;
    for [dx, dy] in LEG_DIRECTIONS {
        let d = Vector::new(dx as f32, dy as f32, 0.0);
        let aux = d * AUX_LENGTH as f32;
        let thigh = d * THIGH_LENGTH as f32;
        let shin = d * SHIN_LENGTH as f32;
        world.insert_collider(limb(Vector::ZERO, aux), Some(torso));
        let hip_at = Vector::new(0.0, 0.0, h) + aux;
        let (thigh_body, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(hip_at)
                .can_sleep(false),
            limb(Vector::ZERO, thigh),
        );
        // z x d: a positive angle about it turns the shin down (flexion); the
        // shin starts at mid-range flexion, as the multibody's reset pose.
        let knee_axis = Vector::Z.cross(d);
        let (shin_body, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(hip_at + thigh)
                .rotation(knee_axis * flexion)
                .can_sleep(false),
            limb(Vector::ZERO, shin),
        );
        let [hip_lo, hip_hi] = joint_range(0);
        let hip = RevoluteJointBuilder::new(Vector::Z)
            .local_anchor1(aux)
            .local_anchor2(Vector::ZERO)
            .limits([hip_lo as f32, hip_hi as f32])
            .motor_model(MotorModel::ForceBased)
            .contacts_enabled(false);
        let [knee_lo, knee_hi] = joint_range(1);
        // The knee axis is the same in both bodies' frames (the shin is
        // turned about it), so the hinge reads the flexion at reset.
        let knee = RevoluteJointBuilder::new(knee_axis)
            .local_anchor1(thigh)
            .local_anchor2(Vector::ZERO)
            .limits([knee_lo as f32, knee_hi as f32])
            .motor_model(MotorModel::ForceBased)
            .contacts_enabled(false);
        joints.push(world.insert_impulse_joint(torso, thigh_body, hip));
        bodies.push((torso, thigh_body));
        joints.push(world.insert_impulse_joint(thigh_body, shin_body, knee));
        bodies.push((thigh_body, shin_body));
    }
    JointedAnt {
        torso,
        torso_collider,
        ground_collider,
        joints: joints.try_into().expect("two hinges per leg"),
        bodies: bodies.try_into().expect("two hinges per leg"),
    }
}

impl JointedAnt {
    /// Hinge `motor`'s axis in the world and its angle and rate.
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
