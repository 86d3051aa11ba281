//! The Ant of PyBullet's `mjcf/ant.xml`, built as one rapier multibody
//! (reduced coordinates: joints cannot drift apart, limits are exact).
//!
//! Geometry (MJCF units, z up, x forward): a sphere torso of radius 0.25 and
//! four legs along (+-1, +-1, 0). Each leg is an auxiliary capsule fixed to the
//! torso (0.2, 0.2 in x, y), a thigh (0.2, 0.2) turning about the vertical axis
//! at the hip, and a shin (0.4, 0.4) turning at the knee about the horizontal
//! axis perpendicular to the leg. All capsules have radius 0.08; every geom has
//! density 5, about 0.91 kg in all. As in MJCF (`conaffinity 0`) the robot's
//! geoms collide with the ground only, never with each other.
//!
//! The knee angle here is the flexion: positive bends the shin down, for all
//! four legs (MJCF flips the sign on two of them by their axis; the physics is
//! the same).

use std::f64::consts::FRAC_1_SQRT_2;

use rapier3d::prelude::*;

/// Legs of the Ant.
pub const LEGS: usize = 4;
/// Motors per leg: hip, knee.
pub const JOINTS_PER_LEG: usize = 2;
/// Motors in all (Sec. V-A: 8 degrees of freedom).
pub const MOTORS: usize = LEGS * JOINTS_PER_LEG;
/// Unit directions of the legs in the torso frame, in MJCF order (front-left,
/// front-right... as ant.xml names them); leg `k` of the paper is index `k - 1`.
pub const LEG_DIRECTIONS: [[f64; 2]; LEGS] = [
    [FRAC_1_SQRT_2, FRAC_1_SQRT_2],
    [-FRAC_1_SQRT_2, FRAC_1_SQRT_2],
    [-FRAC_1_SQRT_2, -FRAC_1_SQRT_2],
    [FRAC_1_SQRT_2, -FRAC_1_SQRT_2],
];
/// Torso sphere radius (ant.xml).
pub const TORSO_RADIUS: f64 = 0.25;
/// Radius of every leg capsule (ant.xml).
pub const LIMB_RADIUS: f64 = 0.08;
/// Density of every geom (ant.xml `density="5.0"`).
pub const DENSITY: f64 = 5.0;
/// Length of the auxiliary segment from the torso centre to the hip: |(0.2, 0.2)|.
pub const AUX_LENGTH: f64 = 0.2 * std::f64::consts::SQRT_2;
/// Length of the thigh, hip to knee: |(0.2, 0.2)|.
pub const THIGH_LENGTH: f64 = 0.2 * std::f64::consts::SQRT_2;
/// Length of the shin, knee to foot: |(0.4, 0.4)|.
pub const SHIN_LENGTH: f64 = 0.4 * std::f64::consts::SQRT_2;
/// Hip range, degrees (Fig. 4: "-40 to 40").
pub const HIP_RANGE_DEG: [f64; 2] = [-40.0, 40.0];
/// Knee flexion range, degrees (Fig. 4: "30 to 100").
pub const KNEE_RANGE_DEG: [f64; 2] = [30.0, 100.0];
/// Flexion a damaged knee is held at, degrees (Sec. V-A, Fig. 6).
pub const DAMAGED_KNEE_DEG: f64 = 30.0;
/// Viscous damping of every hinge, N m s/rad (ant.xml `<joint damping="1">`).
pub const JOINT_DAMPING: f64 = 1.0;
/// Reflected rotor inertia of every hinge, kg m^2 (ant.xml `<joint armature="1">`).
///
/// It dwarfs the limbs' own inertia (a shin is about 0.005 kg m^2 about the
/// knee), so the motors' torque, not the limbs, sets how fast a leg swings:
/// that is what lets a payload (torque scale) slow the robot.
pub const ARMATURE: f64 = 1.0;
/// Gravity, m/s^2.
pub const GRAVITY: f64 = 9.81;
/// Gap left between the feet and the ground at reset, so the robot starts
/// touching nothing and settles onto its feet within a few steps.
pub const RESET_CLEARANCE: f64 = 0.005;

/// The range (radians) of joint `joint` (0 = hip, 1 = knee).
pub fn joint_range(joint: usize) -> [f64; 2] {
    let deg = if joint == 0 {
        HIP_RANGE_DEG
    } else {
        KNEE_RANGE_DEG
    };
    [deg[0].to_radians(), deg[1].to_radians()]
}

/// The middle of a joint's range (radians): where amplitude-0 genes hold it.
pub fn joint_centre(joint: usize) -> f64 {
    let [lo, hi] = joint_range(joint);
    (lo + hi) / 2.0
}

/// Torso-centre height at reset: feet just above the ground with hips at 0 and
/// knees at mid-range flexion.
pub fn reset_height() -> f64 {
    SHIN_LENGTH * joint_centre(1).sin() + LIMB_RADIUS + RESET_CLEARANCE
}

/// Collision group of the robot's geoms.
const ROBOT_GROUP: Group = Group::GROUP_1;
/// Collision group of the ground.
const GROUND_GROUP: Group = Group::GROUP_2;

/// Handles of the Ant's parts inside a [`PhysicsWorld`].
#[derive(Clone, Debug)]
pub struct AntHandles {
    /// The torso (the multibody's root).
    pub torso: RigidBodyHandle,
    /// The torso sphere collider (its ground contact ends the lifespan).
    pub torso_collider: ColliderHandle,
    /// The ground collider.
    pub ground_collider: ColliderHandle,
    /// The multibody the robot is.
    pub multibody: MultibodyIndex,
    /// Link id of every motorised joint, leg-major (hip, knee), as in the genes.
    pub motor_links: [usize; MOTORS],
    /// Index of every motorised joint's degree of freedom in the multibody's
    /// generalised coordinates and velocities.
    pub motor_dofs: [usize; MOTORS],
}

/// The ground and the Ant's bodies, inserted, with the hinges that are to
/// join them: what the multibody ([`build`]) and the jointed candidate
/// ([`crate::jointed`]) share.
pub(crate) struct Parts {
    /// The torso.
    pub torso: RigidBodyHandle,
    /// The torso sphere collider.
    pub torso_collider: ColliderHandle,
    /// The ground collider.
    pub ground_collider: ColliderHandle,
    /// Every hinge, leg-major (hip, knee): parent, child, the joint.
    pub hinges: Vec<(RigidBodyHandle, RigidBodyHandle, RevoluteJointBuilder)>,
}

/// Inserts the ground (friction `friction`) and the Ant's bodies at the
/// reset pose, every shin turned about its knee by `shin_flexion` radians
/// (0 for the multibody, whose joint coordinates place them).
/// Rapier works in f32; the f64 constants are converted here, once.
pub(crate) fn insert_parts(world: &mut PhysicsWorld, friction: f64, shin_flexion: f32) -> Parts {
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

    let mut hinges = Vec::with_capacity(MOTORS);
    for [dx, dy] in LEG_DIRECTIONS {
        let d = Vector::new(dx as f32, dy as f32, 0.0);
        let aux = d * AUX_LENGTH as f32;
        let thigh = d * THIGH_LENGTH as f32;
        let shin = d * SHIN_LENGTH as f32;
        world.insert_collider(limb(Vector::ZERO, aux), Some(torso));

        // z x d: a positive angle about it turns the shin downwards (flexion).
        let knee_axis = Vector::Z.cross(d);
        let hip_at = Vector::new(0.0, 0.0, h) + aux;
        let (thigh_body, _) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(hip_at)
                .can_sleep(false),
            limb(Vector::ZERO, thigh),
        );
        let mut shin_builder = RigidBodyBuilder::dynamic()
            .translation(hip_at + thigh)
            .can_sleep(false);
        if shin_flexion != 0.0 {
            shin_builder = shin_builder.rotation(knee_axis * shin_flexion);
        }
        let (shin_body, _) = world.insert(shin_builder, limb(Vector::ZERO, shin));

        let [hip_lo, hip_hi] = joint_range(0);
        let hip = RevoluteJointBuilder::new(Vector::Z)
            .local_anchor1(aux)
            .local_anchor2(Vector::ZERO)
            .limits([hip_lo as f32, hip_hi as f32])
            .motor_model(MotorModel::ForceBased)
            .contacts_enabled(false);
        // The knee axis is the same in the shin's frame when the shin is
        // turned about it, so the hinge reads `shin_flexion` at reset.
        let [knee_lo, knee_hi] = joint_range(1);
        let knee = RevoluteJointBuilder::new(knee_axis)
            .local_anchor1(thigh)
            .local_anchor2(Vector::ZERO)
            .limits([knee_lo as f32, knee_hi as f32])
            .motor_model(MotorModel::ForceBased)
            .contacts_enabled(false);
        hinges.push((torso, thigh_body, hip));
        hinges.push((thigh_body, shin_body, knee));
    }
    Parts {
        torso,
        torso_collider,
        ground_collider,
        hinges,
    }
}

/// Builds the ground (friction `friction`) and the Ant at its reset pose, as
/// one multibody, with `armature` (kg m^2, normally [`ARMATURE`]) on every
/// hinge, its mass matrices built by `algorithm`.
pub fn build(
    world: &mut PhysicsWorld,
    friction: f64,
    armature: f64,
    algorithm: MultibodyAlgorithm,
) -> AntHandles {
    let Parts {
        torso,
        torso_collider,
        ground_collider,
        hinges,
    } = insert_parts(world, friction, 0.0);
    let joints: Vec<_> = hinges
        .into_iter()
        .map(|(parent, child, hinge)| world.insert_multibody_joint(parent, child, hinge))
        .collect();

    let link = *world
        .multibody_joints
        .rigid_body_link(torso)
        .expect("the torso roots the multibody");
    let mut motor_links = [0; MOTORS];
    for (slot, handle) in motor_links.iter_mut().zip(&joints) {
        let handle = handle.expect("the Ant is a tree, so every joint inserts");
        *slot = world
            .multibody_joints
            .get(handle)
            .expect("joint just inserted")
            .1;
    }

    // Reset pose: knees at mid-range flexion (joint coordinates start at 0, the
    // shins horizontal), hinge damping as in ant.xml, none on the free root.
    let multibody = world
        .multibody_joints
        .get_multibody_mut(link.multibody)
        .expect("the torso's multibody exists");
    let motor_dofs = motor_links.map(|id| multibody.link(id).expect("motor link").assembly_id());
    let mut displacement = vec![0.0; multibody.ndofs()];
    let damping = multibody.damping_mut();
    damping.fill(0.0);
    for (motor, &dof) in motor_dofs.iter().enumerate() {
        damping[dof] = JOINT_DAMPING as f32;
        if motor % JOINTS_PER_LEG == 1 {
            displacement[dof] = joint_centre(1) as f32;
        }
    }
    multibody.apply_displacements(&displacement);
    for &dof in &motor_dofs {
        multibody.armature_mut()[dof] = armature as f32;
    }
    multibody.set_algorithm(algorithm);
    multibody.forward_kinematics(&world.bodies, true);
    multibody.update_rigid_bodies(&mut world.bodies, true);

    AntHandles {
        torso,
        torso_collider,
        ground_collider,
        multibody: link.multibody,
        motor_links,
        motor_dofs,
    }
}

/// Puts the Ant's multibody in `world` at a random configuration of a
/// walking robot's size, as the tests and benchmarks of the multibody
/// algorithms draw them: the free root displaced by up to 0.5 (m, rad) on
/// each axis, every hinge within the first half of its range, every
/// velocity within +-3; then places the links. Returns the multibody.
pub fn randomize_configuration<'w>(
    world: &'w mut PhysicsWorld,
    ant: &AntHandles,
    rng: &mut impl rand::Rng,
) -> &'w mut Multibody {
    let multibody = world
        .multibody_joints
        .get_multibody_mut(ant.multibody)
        .expect("the Ant's multibody is in its world");
    let mut displacement = vec![0.0f32; multibody.ndofs()];
    for d in displacement.iter_mut().take(6) {
        *d = rng.random_range(-0.5..0.5);
    }
    for (motor, &dof) in ant.motor_dofs.iter().enumerate() {
        let [lo, hi] = joint_range(motor % JOINTS_PER_LEG);
        displacement[dof] = rng.random_range(0.0..(hi - lo) as f32) * 0.5;
    }
    multibody.apply_displacements(&displacement);
    for v in multibody.generalized_velocity_mut().iter_mut() {
        *v = rng.random_range(-3.0..3.0);
    }
    multibody.forward_kinematics(&world.bodies, false);
    multibody.update_rigid_bodies(&mut world.bodies, false);
    multibody
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_touches_the_ground_and_never_itself() {
        let mut world = PhysicsWorld::new();
        let ant = build(
            &mut world,
            1.0,
            ARMATURE,
            crate::simulation::MULTIBODY_ALGORITHM,
        );
        let ground = world.colliders[ant.ground_collider].collision_groups();
        let robot: Vec<InteractionGroups> = world
            .colliders
            .iter()
            .filter(|(h, _)| *h != ant.ground_collider)
            .map(|(_, c)| c.collision_groups())
            .collect();
        // Torso sphere + 4 aux capsules on the torso, 4 thighs, 4 shins.
        assert_eq!(robot.len(), 13);
        for a in &robot {
            assert!(a.test(ground), "every robot geom touches the ground");
            for b in &robot {
                assert!(!a.test(*b), "robot geoms must not collide with each other");
            }
        }
    }

    #[test]
    fn the_mass_is_ant_xml_s() {
        let mut world = PhysicsWorld::new();
        let ant = build(
            &mut world,
            1.0,
            ARMATURE,
            crate::simulation::MULTIBODY_ALGORITHM,
        );
        let mass: f32 = world
            .bodies
            .iter()
            .filter(|(_, b)| b.is_dynamic())
            .map(|(_, b)| b.mass())
            .sum();
        // Sphere 0.327 + 8 short capsules 0.039 + 4 shins 0.068 = 0.91 kg.
        assert!((mass - 0.91).abs() < 0.01, "mass {mass}");
        assert!(world.bodies[ant.torso].is_dynamic());
    }
}
