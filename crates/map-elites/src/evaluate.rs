//! Evaluating one genotype into a repertoire entry, in two parts: the
//! execution, which places the gait in a cell and scores it, and the arc
//! fit, which only a gait that enters the archive needs (see `offer_all`).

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

/// An executed genotype that landed in the grid: everything of its [`Gait`]
/// but the arc.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The genotype.
    pub genes: [f64; GENE_COUNT],
    /// Where it landed.
    pub cell: [u16; 2],
    /// Its [`fitness`].
    pub fitness: f64,
    /// The execution, whose trajectory the arc is fitted to.
    pub execution: Execution,
}

impl Candidate {
    /// The repertoire entry: the arc fitted to the trajectory.
    pub fn describe(&self) -> Result<Gait, EvaluationError> {
        let e = &self.execution;
        let arc = fit_arc(&e.trajectory)?;
        Ok(Gait {
            genes: self.genes,
            cell: self.cell,
            fitness: self.fitness,
            displacement: e.displacement,
            yaw_change: e.yaw_change,
            arc: arc.params,
            arc_fit_loss: arc.loss,
            lifespan_steps: e.lifespan as u32,
            electrical_cost: e.electrical_cost,
            baseline: None,
        })
    }
}

/// Executes `genes`: `None` if the gait lands outside the grid, an error if
/// the genes or the simulation were refused.
pub fn execute_candidate(
    genes: &[f64; GENE_COUNT],
    environment: &Environment,
    grid: &Grid,
    seed: u64,
) -> Option<Result<Candidate, EvaluationError>> {
    let run = || -> Result<Option<Candidate>, EvaluationError> {
        let validated = Genes::new(*genes)?;
        let execution = execute(&validated, environment, seed)?;
        let Some(cell) = grid.cell_of(execution.displacement) else {
            return Ok(None);
        };
        Ok(Some(Candidate {
            genes: *genes,
            cell,
            fitness: fitness(&execution),
            execution,
        }))
    };
    run().transpose()
}

/// Executes `genes` and describes the result as a gait of `grid`: `None` if it
/// lands outside the grid, an error if the simulation or the arc fit failed.
pub fn evaluate(
    genes: &[f64; GENE_COUNT],
    environment: &Environment,
    grid: &Grid,
    seed: u64,
) -> Option<Result<Gait, EvaluationError>> {
    execute_candidate(genes, environment, grid, seed).map(|c| c?.describe())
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
