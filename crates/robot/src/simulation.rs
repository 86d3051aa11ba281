//! One Ant in one environment, stepped by the periodic controller through
//! PD position motors (Eq. 54).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::prelude::*;

use crate::SimError;
use crate::ant::{self, AntHandles, DAMAGED_KNEE_DEG, JOINTS_PER_LEG, MOTORS, TORSO_RADIUS};
use crate::controller::{Genes, PeriodicController};
use crate::environment::Environment;
use crate::jointed::JointedAnt;

/// Simulation step, seconds (Sec. V-A: 100 steps per 1 s period).
pub const DT: f64 = 0.01;
/// Rapier solver substeps per step (see [`AntSimulation::new`]).
pub const SOLVER_SUBSTEPS: usize = 2;
/// PGS iterations per substep (rapier's default; see [`SolverSettings`]).
pub const PGS_ITERATIONS: usize = 1;
/// How the multibody's mass matrices are built and factorised (the vendored
/// rapier's patch, `vendor/README.md`; see [`SolverSettings`]): stage 3,
/// chosen by the calibration's rule (the crate README, "Stage 3").
pub const MULTIBODY_ALGORITHM: MultibodyAlgorithm = MultibodyAlgorithm::SparseTreeExplicit;
/// A fingerprint of the robot's physics: the hash of 12 executions by the
/// calibrated settings, which `tests/multibody_algorithms.rs` recomputes, so
/// a change that moves any bit of an execution cannot land without changing
/// this. Artifacts made by simulating (the repertoire stage of `colearn
/// paper` and `colearn demo`) carry it in their stage key, so a folder built
/// on other physics is rebuilt, not reused. Stage 3's, since 2026-12-25.
pub const PHYSICS_FINGERPRINT: u64 = 0x325a_cad6_6e8f_a71c;
/// The multibody algorithms by the short names the benchmarks and the
/// calibration take (`dense,ancestors,sparse,explicit`).
pub const MULTIBODY_ALGORITHM_NAMES: [(&str, MultibodyAlgorithm); 4] = [
    ("dense", MultibodyAlgorithm::Dense),
    ("ancestors", MultibodyAlgorithm::DenseAncestors),
    ("sparse", MultibodyAlgorithm::SparseTree),
    ("explicit", MultibodyAlgorithm::SparseTreeExplicit),
];

/// The algorithm of [`MULTIBODY_ALGORITHM_NAMES`] called `name`.
pub fn multibody_algorithm_named(name: &str) -> Result<MultibodyAlgorithm, SimError> {
    MULTIBODY_ALGORITHM_NAMES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, a)| a)
        .ok_or_else(|| {
            let known: Vec<_> = MULTIBODY_ALGORITHM_NAMES.iter().map(|(n, _)| *n).collect();
            SimError::InvalidConfig(format!(
                "multibody algorithm {name:?}: one of {}",
                known.join(", ")
            ))
        })
}
/// Proportional gain of the hip motors, action units per radian (Sec. V-A).
pub const HIP_KP: f64 = 1.43;
/// Derivative gain of the hip motors, action units per rad/s (Sec. V-A).
pub const HIP_KD: f64 = 0.072;
/// Proportional gain of the knee motors (Sec. V-A).
pub const KNEE_KP: f64 = 1.637;
/// Derivative gain of the knee motors (Sec. V-A).
pub const KNEE_KD: f64 = 0.082;
/// The motor command is clamped to +-1 action unit (Sec. V-A).
pub const ACTION_LIMIT: f64 = 1.0;
/// Torque of one action unit in PyBullet's Ant: power 2.5 x power_coef 100.
pub const PYBULLET_TORQUE_PER_ACTION: f64 = 250.0;
/// Torque of one action unit here, N m: calibrated, a tenth of PyBullet's 250
/// (see the crate README). At 250 N m the 0.91 kg Ant tracks its targets
/// almost perfectly, so torque scale 0.7 hardly changes a gait; at 25 N m, with
/// ant.xml's armature, the motors saturate in fast swings, so a payload slows
/// the robot, while its fastest gaits still go several metres in 4 s (the
/// calibration table of the crate README).
pub const TORQUE_PER_ACTION: f64 = 25.0;
/// The torso counts as touching the ground when its centre is this close to
/// one radius above it.
pub const GROUND_CONTACT_MARGIN: f64 = 0.01;

/// The robot's motor calibration: the two constants that turn the paper's
/// action units into this simulator's torques (see the crate README). The
/// defaults are the calibrated values; other values exist to reproduce the
/// calibration (`examples/calibrate.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorCalibration {
    /// N m per action unit.
    pub torque_per_action: f64,
    /// Reflected rotor inertia per hinge, kg m^2.
    pub armature: f64,
}

impl Default for MotorCalibration {
    fn default() -> Self {
        Self {
            torque_per_action: TORQUE_PER_ACTION,
            armature: ant::ARMATURE,
        }
    }
}

impl MotorCalibration {
    fn validate(&self) -> Result<(), SimError> {
        let ok = self.torque_per_action.is_finite()
            && self.torque_per_action > 0.0
            && self.armature.is_finite()
            && self.armature >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(SimError::InvalidConfig(format!(
                "torque per action must be positive and armature non-negative, got {self:?}"
            )))
        }
    }
}

/// Eq. 54 gains (Kp, Kd) of joint `joint` (0 = hip, 1 = knee).
pub fn gains(joint: usize) -> (f64, f64) {
    if joint == 0 {
        (HIP_KP, HIP_KD)
    } else {
        (KNEE_KP, KNEE_KD)
    }
}

/// Rapier's solver settings: the knobs the calibration tables compare
/// (`examples/calibrate.rs`), the calibrated ones by default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolverSettings {
    /// Substeps per step (rapier's `num_solver_iterations`). Each rebuilds
    /// the multibody's mass matrices and their factorisations.
    pub substeps: usize,
    /// PGS iterations per substep (rapier's `num_internal_pgs_iterations`):
    /// the constraints solved again without rebuilding the mass matrix.
    pub pgs_iterations: usize,
    /// How the multibody's mass matrices are assembled and factorised:
    /// `Dense` is rapier 0.36.1's, the others the vendored patch's stages.
    pub multibody: MultibodyAlgorithm,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            substeps: SOLVER_SUBSTEPS,
            pgs_iterations: PGS_ITERATIONS,
            multibody: MULTIBODY_ALGORITHM,
        }
    }
}

/// How the Ant's bodies are held together.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BodyModel {
    /// One multibody in reduced coordinates (the calibrated robot).
    #[default]
    Multibody,
    /// Free bodies and impulse joints: a speed candidate without armature
    /// ([`crate::jointed`]).
    Jointed,
}

/// The Ant's bodies in the world.
enum Body {
    Multibody(AntHandles),
    Jointed(JointedAnt),
}

/// A live simulation of one Ant.
pub struct AntSimulation {
    world: PhysicsWorld,
    ant: Body,
    controller: PeriodicController,
    environment: Environment,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
    torque_per_action: f64,
    step: usize,
}

impl std::fmt::Debug for AntSimulation {
    // PhysicsWorld has no Debug; show what identifies the simulation.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AntSimulation")
            .field("environment", &self.environment)
            .field("step", &self.step)
            .finish_non_exhaustive()
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug)]
pub struct StepReport {
    /// The PD command of every motor before clamping to +-1, action units.
    pub actions: [f64; MOTORS],
    /// Joint velocities at the start of the step, rad/s.
    pub joint_velocities: [f64; MOTORS],
}

impl AntSimulation {
    /// The Ant at its reset pose in `environment`, driven by `genes`; `seed`
    /// drives the perturbation.
    pub fn new(genes: &Genes, environment: &Environment, seed: u64) -> Result<Self, SimError> {
        Self::with_calibration(genes, environment, seed, &MotorCalibration::default())
    }

    /// [`AntSimulation::new`] with another motor calibration.
    pub fn with_calibration(
        genes: &Genes,
        environment: &Environment,
        seed: u64,
        calibration: &MotorCalibration,
    ) -> Result<Self, SimError> {
        Self::with_settings(
            genes,
            environment,
            seed,
            calibration,
            SolverSettings::default(),
            BodyModel::Multibody,
        )
    }

    /// [`AntSimulation::with_calibration`] with other solver settings (at
    /// least one substep and one PGS iteration) and bodies, to judge them
    /// against the calibrated ones (`examples/calibrate.rs`).
    pub fn with_settings(
        genes: &Genes,
        environment: &Environment,
        seed: u64,
        calibration: &MotorCalibration,
        solver: SolverSettings,
        body: BodyModel,
    ) -> Result<Self, SimError> {
        environment.validate()?;
        calibration.validate()?;
        if solver.substeps == 0 || solver.pgs_iterations == 0 {
            return Err(SimError::InvalidConfig(format!(
                "at least one solver substep and one PGS iteration, got {solver:?}"
            )));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -ant::GRAVITY as f32);
        world.integration_parameters.dt = DT as f32;
        // Without friction in the position-correction pass, penetration
        // recovery lets the feet creep: a holding robot drifts centimetres in
        // 4 s with it off, a fraction of a millimetre with it on (the crate
        // README's calibration).
        world.integration_parameters.friction_in_bias_pass = true;
        // Two substeps of 5 ms: the statistics of 200 random gaits (median and
        // p90 distance in four environments) match four substeps closely, and
        // a step is cheaper (the crate README's calibration).
        world.integration_parameters.num_solver_iterations = solver.substeps;
        world.integration_parameters.num_internal_pgs_iterations = solver.pgs_iterations;
        let ant = match body {
            BodyModel::Multibody => Body::Multibody(ant::build(
                &mut world,
                environment.friction,
                calibration.armature,
                solver.multibody,
            )),
            BodyModel::Jointed => {
                Body::Jointed(crate::jointed::build(&mut world, environment.friction))
            }
        };
        let noise = (environment.perturbation > 0.0)
            .then(|| Normal::new(0.0, environment.perturbation).expect("validated std"));
        Ok(Self {
            world,
            ant,
            controller: PeriodicController::new(genes),
            environment: *environment,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise,
            torque_per_action: calibration.torque_per_action,
            step: 0,
        })
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.step
    }

    fn multibody<'a>(world: &'a PhysicsWorld, ant: &AntHandles) -> &'a Multibody {
        world
            .multibody_joints
            .get_multibody(ant.multibody)
            .expect("the Ant's multibody lives as long as the world")
    }

    fn torso(&self) -> RigidBodyHandle {
        match &self.ant {
            Body::Multibody(a) => a.torso,
            Body::Jointed(a) => a.torso,
        }
    }

    /// Joint angles (radians): hips about the vertical, knees as flexion.
    pub fn joint_angles(&self) -> [f64; MOTORS] {
        match &self.ant {
            Body::Multibody(ant) => {
                let mb = Self::multibody(&self.world, ant);
                ant.motor_links.map(|id| {
                    let link = mb.link(id).expect("motor link");
                    f64::from(link.joint.coords()[JointAxis::AngX as usize])
                })
            }
            Body::Jointed(ant) => std::array::from_fn(|m| ant.hinge(&self.world, m).0),
        }
    }

    /// Joint angular velocities, rad/s.
    pub fn joint_velocities(&self) -> [f64; MOTORS] {
        match &self.ant {
            Body::Multibody(ant) => {
                let v = Self::multibody(&self.world, ant).generalized_velocity();
                ant.motor_dofs.map(|dof| f64::from(v[dof]))
            }
            Body::Jointed(ant) => std::array::from_fn(|m| ant.hinge(&self.world, m).1),
        }
    }

    /// Torso centre, world frame.
    pub fn torso_position(&self) -> [f64; 3] {
        let p = self.world.bodies[self.torso()].translation();
        [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
    }

    /// Torso heading: the angle of its forward (x) axis projected on the ground.
    pub fn torso_yaw(&self) -> f64 {
        let forward = self.world.bodies[self.torso()].rotation() * Vector::X;
        f64::from(forward.y).atan2(f64::from(forward.x))
    }

    /// Whether the torso sphere touches the ground (ends the lifespan).
    pub fn torso_touches_ground(&self) -> bool {
        self.torso_position()[2] <= TORSO_RADIUS + GROUND_CONTACT_MARGIN
    }

    /// Sets every motor's PD target for the current step and advances the
    /// physics by [`DT`].
    pub fn step(&mut self) -> StepReport {
        let angles = self.joint_angles();
        let velocities = self.joint_velocities();
        let torque = self.torque_per_action * self.environment.torque_scale;
        let damaged = self.environment.damage.leg_index();
        let mut actions = [0.0; MOTORS];
        let mut targets = [(0.0, 0.0); MOTORS];
        for motor in 0..MOTORS {
            let (leg, joint) = (motor / JOINTS_PER_LEG, motor % JOINTS_PER_LEG);
            let (mut target, rate) = if joint == 1 && damaged == Some(leg) {
                (DAMAGED_KNEE_DEG.to_radians(), 0.0)
            } else {
                (
                    self.controller.target(motor, self.step),
                    self.controller.target_rate(motor, self.step, DT),
                )
            };
            if let Some(noise) = &self.noise {
                target += noise.sample(&mut self.rng);
            }
            let (kp, kd) = gains(joint);
            actions[motor] = kp * (target - angles[motor]) + kd * (rate - velocities[motor]);
            targets[motor] = (target, rate);
        }

        match &self.ant {
            Body::Multibody(ant) => {
                let multibody = self
                    .world
                    .multibody_joints
                    .get_multibody_mut(ant.multibody)
                    .expect("the Ant's multibody lives as long as the world");
                for (motor, &link_id) in ant.motor_links.iter().enumerate() {
                    let (kp, kd) = gains(motor % JOINTS_PER_LEG);
                    let (target, rate) = targets[motor];
                    // Rapier's implicit motor: force = stiffness * e + damping
                    // * de/dt, clamped to max_force. With stiffness = Kp * T,
                    // damping = Kd * T and max_force = T this is Eq. 54 with
                    // its +-1 clamp, in N m, solved implicitly so the stiff
                    // PD stays stable at dt = 0.01.
                    let link = multibody.link_mut(link_id).expect("motor link");
                    link.joint
                        .data
                        .set_motor(
                            JointAxis::AngX,
                            target as f32,
                            rate as f32,
                            (kp * torque) as f32,
                            (kd * torque) as f32,
                        )
                        .set_motor_max_force(JointAxis::AngX, (ACTION_LIMIT * torque) as f32);
                }
            }
            Body::Jointed(ant) => {
                for (motor, &(target, rate)) in targets.iter().enumerate() {
                    let (kp, kd) = gains(motor % JOINTS_PER_LEG);
                    let pd = crate::jointed::HingeMotor {
                        target,
                        rate,
                        kp: kp * torque,
                        kd: kd * torque,
                        max_torque: ACTION_LIMIT * torque,
                    };
                    ant.set_motor(&mut self.world, motor, &pd);
                }
            }
        }
        self.world.step();
        self.step += 1;
        StepReport {
            actions,
            joint_velocities: velocities,
        }
    }
}
