//! One execution of a gait: 4 s from the reset pose, measured in the start
//! frame (Sec. V-B).

use dynamics::{TrajectoryPoint, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::ant::MOTORS;
use crate::controller::Genes;
use crate::environment::Environment;
use crate::simulation::{AntSimulation, DT, MotorCalibration};

/// Steps of one execution: 4 s at dt 0.01 (Sec. V-B).
pub const EXECUTION_STEPS: usize = 400;
/// A trajectory sample every this many steps: 20 Hz, above the 10 Hz the arc
/// fit needs.
pub const TRAJECTORY_EVERY: usize = 5;
/// Weight of the electrical power term, per step (pybullet_envs'
/// `electricity_cost`, the cost the paper cites, ref. 41).
pub const ELECTRICITY_COST: f64 = 2.0;
/// Weight of the squared-command (stall torque) term, per step
/// (pybullet_envs' `stall_torque_cost`).
pub const STALL_TORQUE_COST: f64 = 0.1;
/// pybullet_envs scales joint speeds by this before the power term.
pub const JOINT_SPEED_SCALE: f64 = 0.1;

/// How long to run and how often to sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExecutionConfig {
    /// Physics steps to run.
    pub steps: usize,
    /// Steps between trajectory samples.
    pub trajectory_every: usize,
    /// The motor calibration (the default is the calibrated robot).
    pub calibration: MotorCalibration,
    /// Rapier's solver settings (the default is the calibrated one).
    pub solver: crate::simulation::SolverSettings,
    /// How the bodies are held together (the default is the calibrated one).
    pub body: crate::simulation::BodyModel,
}

impl Default for ExecutionConfig {
    fn default() -> Self {
        Self {
            steps: EXECUTION_STEPS,
            trajectory_every: TRAJECTORY_EVERY,
            calibration: MotorCalibration::default(),
            solver: crate::simulation::SolverSettings::default(),
            body: crate::simulation::BodyModel::Multibody,
        }
    }
}

/// The outcome of one execution, in the start frame (x forward, y left).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// Final torso displacement (dx, dy).
    pub displacement: [f64; 2],
    /// Heading change, radians in (-pi, pi] ([`dynamics::wrap_angle`]).
    pub yaw_change: f64,
    /// Torso positions from (0, 0, 0) to the end, every [`TRAJECTORY_EVERY`] steps.
    pub trajectory: Vec<TrajectoryPoint>,
    /// Steps before the torso first touched the ground (all steps if never).
    pub lifespan: usize,
    /// Steps simulated.
    pub steps: usize,
    /// Accumulated electrical cost (see [`ELECTRICITY_COST`]).
    pub electrical_cost: f64,
    /// Torso-centre height at the end, metres (sag and falls show here).
    pub final_height: f64,
}

/// Runs `genes` for 4 s in `environment`; `seed` drives the perturbation.
/// The same arguments give the same bits.
pub fn execute(genes: &Genes, environment: &Environment, seed: u64) -> Result<Execution, SimError> {
    execute_with(
        &ExecutionConfig::default(),
        genes,
        environment,
        seed,
        |_| {},
    )
}

/// [`execute`] with a chosen length and sampling, calling `observe` after
/// every step (tests use it to watch the joints).
pub fn execute_with(
    config: &ExecutionConfig,
    genes: &Genes,
    environment: &Environment,
    seed: u64,
    mut observe: impl FnMut(&AntSimulation),
) -> Result<Execution, SimError> {
    if config.steps == 0 || config.trajectory_every == 0 {
        return Err(SimError::InvalidConfig(
            "steps and trajectory sampling must be positive".into(),
        ));
    }
    let mut sim = AntSimulation::with_settings(
        genes,
        environment,
        seed,
        &config.calibration,
        config.solver,
        config.body,
    )?;
    let [x0, y0, _] = sim.torso_position();
    let yaw0 = sim.torso_yaw();
    let (sin0, cos0) = yaw0.sin_cos();
    let to_start_frame = |[x, y, _]: [f64; 3]| {
        let (dx, dy) = (x - x0, y - y0);
        [cos0 * dx + sin0 * dy, -sin0 * dx + cos0 * dy]
    };

    let mut trajectory = Vec::with_capacity(config.steps / config.trajectory_every + 2);
    trajectory.push(TrajectoryPoint::ORIGIN);
    let mut lifespan = None;
    let mut electrical_cost = 0.0;
    for _ in 0..config.steps {
        let report = sim.step();
        electrical_cost += step_cost(&report.actions, &report.joint_velocities);
        observe(&sim);
        let k = sim.steps();
        if lifespan.is_none() && sim.torso_touches_ground() {
            lifespan = Some(k - 1);
        }
        if k % config.trajectory_every == 0 || k == config.steps {
            let position = sim.torso_position();
            if position.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Diverged { step: k });
            }
            let [x, y] = to_start_frame(position);
            trajectory.push(TrajectoryPoint::new(k as f64 * DT, x, y));
        }
    }
    let displacement = to_start_frame(sim.torso_position());
    let yaw_change = wrap_angle(sim.torso_yaw() - yaw0);
    if !electrical_cost.is_finite() || !yaw_change.is_finite() {
        return Err(SimError::Diverged { step: config.steps });
    }
    Ok(Execution {
        displacement,
        yaw_change,
        trajectory,
        lifespan: lifespan.unwrap_or(config.steps),
        steps: config.steps,
        electrical_cost,
        final_height: sim.torso_position()[2],
    })
}

/// pybullet_envs' per-step electrical cost: mean power plus mean squared command.
fn step_cost(actions: &[f64; MOTORS], velocities: &[f64; MOTORS]) -> f64 {
    let n = MOTORS as f64;
    let mut power = 0.0;
    let mut stall = 0.0;
    for (a, v) in actions.iter().zip(velocities) {
        let a = a.clamp(-1.0, 1.0);
        power += (a * JOINT_SPEED_SCALE * v).abs();
        stall += a * a;
    }
    ELECTRICITY_COST * power / n + STALL_TORQUE_COST * stall / n
}
