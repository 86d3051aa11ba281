//! One deployment-like execution of a gait, described in both
//! representations; the unit of work of every offline stage.

use dynamics::{EnvironmentLabel, Gait, Outcome, TrajectoryPoint, fit_arc};
use robot::controller::Genes;

use crate::environments::simulated;
use crate::error::{OfflineError, Result};

/// Executes `gait` (index `index`, for messages) in `label` with `seed`:
/// its outcome and its trajectory.
pub fn run(
    gait: &Gait,
    index: usize,
    label: &EnvironmentLabel,
    seed: u64,
) -> Result<(Outcome, Vec<TrajectoryPoint>)> {
    run_with_yaw(gait, index, label, seed).map(|(o, t, _)| (o, t))
}

/// [`run`], with the change of the robot's yaw over the execution too.
pub fn run_with_yaw(
    gait: &Gait,
    index: usize,
    label: &EnvironmentLabel,
    seed: u64,
) -> Result<(Outcome, Vec<TrajectoryPoint>, f64)> {
    let fail = |source| OfflineError::Execution {
        gait: index,
        environment: label.to_string(),
        source,
    };
    let genes = Genes::new(gait.genes).map_err(fail)?;
    let e = robot::execute::execute(&genes, &simulated(label), seed).map_err(fail)?;
    let arc = fit_arc(&e.trajectory)
        .map_err(|source| OfflineError::ArcFit {
            gait: index,
            source,
        })?
        .params;
    Ok((
        Outcome {
            displacement: e.displacement,
            arc,
        },
        e.trajectory,
        e.yaw_change,
    ))
}
