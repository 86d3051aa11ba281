//! Evaluating one genotype into a repertoire entry.

use dynamics::{Gait, Grid, fit_arc};

use robot::SimError;
use robot::controller::{GENE_COUNT, Genes};
use robot::environment::Environment;
use robot::execute::{Execution, execute};

/// Fitness reward per step alive (pybullet_envs' alive bonus, +1 per step).
pub const ALIVE_REWARD_PER_STEP: f64 = 1.0;

/// Sec. V-B: "a reward of the lifespan (number of timesteps before the body of
/// the robot hits the ground) penalized by the electrical cost".
pub fn fitness(execution: &Execution) -> f64 {
    ALIVE_REWARD_PER_STEP * execution.lifespan as f64 - execution.electrical_cost
}

/// Executes `genes` and describes the result as a gait of `grid`: `None` if it
/// lands outside the grid, an error if the simulation or the arc fit failed.
pub fn evaluate(
    genes: &[f64; GENE_COUNT],
    environment: &Environment,
    grid: &Grid,
    seed: u64,
) -> Option<Result<Gait, EvaluationError>> {
    let run = || -> Result<Option<Gait>, EvaluationError> {
        let validated = Genes::new(*genes)?;
        let e = execute(&validated, environment, seed)?;
        let Some(cell) = grid.cell_of(e.displacement) else {
            return Ok(None);
        };
        let arc = fit_arc(&e.trajectory)?;
        Ok(Some(Gait {
            genes: *genes,
            cell,
            fitness: fitness(&e),
            displacement: e.displacement,
            yaw_change: e.yaw_change,
            arc: arc.params,
            arc_fit_loss: arc.loss,
            lifespan_steps: e.lifespan as u32,
            electrical_cost: e.electrical_cost,
            baseline: None,
        }))
    };
    run().transpose()
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// The simulation refused or diverged.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The arc fit failed.
    #[error(transparent)]
    Arc(#[from] dynamics::ArcFitError),
}
