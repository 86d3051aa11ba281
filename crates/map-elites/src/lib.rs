//! MAP-Elites (Algorithm 1, Sec. II-A and V-B): a repertoire of diverse,
//! efficient gaits over the final (x, y) displacement.
//!
//! Every iteration picks parents among the filled cells, makes offspring by
//! Algorithm 3 ([`Crossover`]), evaluates them in parallel and offers them to
//! the archive in offspring order, so the result depends on the seed only,
//! never on the thread count. Each iteration draws from its own ChaCha8 stream
//! (`stream = iteration + 1`; the initial population uses stream 0), so a run
//! resumed from a checkpoint continues exactly where it stopped.

mod checkpoint;
mod crossover;
mod evaluate;
pub mod repertoire_plot;

use std::path::{Path, PathBuf};
use std::time::Instant;

use dynamics::{Grid, Offer, Repertoire};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use checkpoint::MapElitesCheckpoint;
pub use crossover::Crossover;
pub use evaluate::{Candidate, EvaluationError, evaluate, execute_candidate, fitness};

use robot::controller::GENE_COUNT;
use robot::environment::Environment;

/// Parents per iteration (Sec. V-B: "128 off-springs from 8 selected parents").
pub const PARENTS: usize = 8;
/// Offspring per iteration (Sec. V-B).
pub const OFFSPRING: usize = 128;
/// Iterations of the paper's run (Sec. V-B: "4000 iterations").
pub const PAPER_ITERATIONS: usize = 4000;
/// Random genotypes evaluated before the main loop (Algorithm 1's `G`). The
/// paper does not state it; 1024 (8 iterations' worth) seeds enough cells
/// that parent selection starts diverse (how many: `docs/measurements.md`).
pub const PAPER_INITIAL_POPULATION: usize = 1024;
/// The quick preset's iterations: a useful repertoire in minutes on 2 cores.
pub const QUICK_ITERATIONS: usize = 100;
/// The quick preset's initial population.
pub const QUICK_INITIAL_POPULATION: usize = 512;

/// A named set of MAP-Elites settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// A useful repertoire in minutes on 2 cores.
    Quick,
    /// The paper's run: 4000 iterations of 128 offspring (hours).
    Paper,
}

/// Everything that determines a MAP-Elites result (the seed included).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapElitesConfig {
    /// The archive grid over the final displacement (32x32 on [-4.8, 4.8]^2).
    pub grid: Grid,
    /// Random genotypes evaluated first.
    pub initial_population: usize,
    /// Main-loop iterations.
    pub iterations: usize,
    /// Parents drawn (uniformly, with replacement) from the filled cells.
    pub parents: usize,
    /// Offspring per iteration.
    pub offspring: usize,
    /// Algorithm 3's rates.
    pub crossover: Crossover,
    /// Where gaits are evaluated: the default simulation settings, without
    /// perturbation, as the paper's baseline (Sec. V-B).
    pub environment: Environment,
    /// The seed of the whole run.
    pub seed: u64,
}

impl MapElitesConfig {
    /// The settings of a preset, with `seed`.
    pub fn preset(preset: Preset, seed: u64) -> Self {
        let (initial_population, iterations) = match preset {
            Preset::Quick => (QUICK_INITIAL_POPULATION, QUICK_ITERATIONS),
            Preset::Paper => (PAPER_INITIAL_POPULATION, PAPER_ITERATIONS),
        };
        Self {
            grid: Grid::default(),
            initial_population,
            iterations,
            parents: PARENTS,
            offspring: OFFSPRING,
            crossover: Crossover::default(),
            environment: Environment::default().with_perturbation(0.0),
            seed,
        }
    }

    /// Checks the settings, naming the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        self.grid.validate().map_err(|e| e.to_string())?;
        self.crossover.validate()?;
        self.environment.validate().map_err(|e| e.to_string())?;
        if self.initial_population == 0 {
            return Err("the initial population must not be empty".into());
        }
        if self.parents == 0 || self.offspring == 0 {
            return Err("parents and offspring must be positive".into());
        }
        Ok(())
    }

    /// Whether a checkpoint made with `other` can be continued with `self`:
    /// everything must match except the number of iterations.
    fn same_run_as(&self, other: &Self) -> bool {
        let mut a = self.clone();
        a.iterations = other.iterations;
        a == *other
    }
}

/// How to run (none of it changes the result).
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Evaluation threads.
    pub threads: usize,
    /// Write a checkpoint every this many iterations (0: never).
    pub checkpoint_every: usize,
    /// The checkpoint file.
    pub checkpoint: Option<PathBuf>,
    /// Continue from the checkpoint if there is one.
    pub resume: bool,
    /// Stop after this many iterations of this call (tests use it to stand in
    /// for a killed run); `None` runs to the end.
    pub stop_after: Option<usize>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            threads: parallel::default_threads(),
            checkpoint_every: 10,
            checkpoint: None,
            resume: false,
            stop_after: None,
        }
    }
}

/// Progress after the initial population and after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Iterations done (0 after the initial population).
    pub iteration: usize,
    /// Iterations in all.
    pub iterations: usize,
    /// Filled cells.
    pub filled: usize,
    /// QD score: the sum of the elites' fitness.
    pub qd_score: f64,
    /// Evaluations so far, this run and any it resumed.
    pub evaluations: u64,
    /// Evaluations per second in this call.
    pub evaluations_per_second: f64,
}

/// What can go wrong in a MAP-Elites run.
#[derive(Debug, thiserror::Error)]
pub enum MapElitesError {
    /// Bad settings.
    #[error("invalid MAP-Elites settings: {0}")]
    Config(String),
    /// The checkpoint could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] dynamics::ArtifactError),
    /// The checkpoint belongs to a run with other settings.
    #[error(
        "checkpoint {0} was made with other settings (seed, grid, rates or environment); remove it or run without --resume"
    )]
    CheckpointMismatch(PathBuf),
    /// The archive refused a gait (a bug: evaluated gaits are checked).
    #[error("archive update failed: {0}")]
    Archive(#[from] dynamics::RepertoireError),
}

/// The result of a run.
#[derive(Debug)]
pub struct MapElitesOutcome {
    /// The archive.
    pub repertoire: Repertoire,
    /// Iterations done in all.
    pub iterations_done: usize,
    /// Whether every configured iteration ran.
    pub complete: bool,
    /// Evaluations in all.
    pub evaluations: u64,
    /// Evaluations that failed (the simulation diverged, or the arc fit of a
    /// gait that would have entered the archive failed); they are skipped.
    pub failed_evaluations: u64,
}

/// Runs MAP-Elites; `progress` is called after the initial population and
/// after every iteration.
pub fn run(
    config: &MapElitesConfig,
    options: &RunOptions,
    mut progress: impl FnMut(&Progress),
) -> Result<MapElitesOutcome, MapElitesError> {
    config.validate().map_err(MapElitesError::Config)?;
    let started = Instant::now();
    let threads = options.threads.max(1);

    let resumed = match (&options.checkpoint, options.resume) {
        (Some(path), true) if path.exists() => {
            let ck = MapElitesCheckpoint::load(path)?;
            if !config.same_run_as(&ck.config) {
                return Err(MapElitesError::CheckpointMismatch(path.clone()));
            }
            Some(ck)
        }
        _ => None,
    };
    let (mut repertoire, mut done, mut evaluations, mut failed) = match resumed {
        Some(ck) => (
            ck.repertoire,
            ck.iterations_done,
            ck.evaluations,
            ck.failed_evaluations,
        ),
        None => {
            let mut repertoire = Repertoire::empty(config.grid)?;
            let mut rng = stream(config.seed, 0);
            let genes: Vec<[f64; GENE_COUNT]> = (0..config.initial_population)
                .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
                .collect();
            let failed = offer_all(config, &mut repertoire, &genes, 0, threads)?;
            (repertoire, 0, genes.len() as u64, failed)
        }
    };
    let evaluations_at_start = evaluations;
    let report = |iteration: usize, repertoire: &Repertoire, evaluations: u64| Progress {
        iteration,
        iterations: config.iterations,
        filled: repertoire.filled_cells(),
        qd_score: repertoire.gaits().iter().map(|g| g.fitness).sum(),
        evaluations,
        evaluations_per_second: (evaluations - evaluations_at_start).max(1) as f64
            / started.elapsed().as_secs_f64(),
    };
    progress(&report(done, &repertoire, evaluations));

    let mut this_call = 0;
    while done < config.iterations && options.stop_after.is_none_or(|n| this_call < n) {
        let mut rng = stream(config.seed, done as u64 + 1);
        let elites = repertoire.gaits();
        let parents: Vec<[f64; GENE_COUNT]> = (0..config.parents)
            .map(|_| elites[rng.random_range(0..elites.len())].genes)
            .collect();
        let children = config
            .crossover
            .offspring(&parents, config.offspring, &mut rng);
        failed += offer_all(config, &mut repertoire, &children, evaluations, threads)?;
        evaluations += children.len() as u64;
        done += 1;
        this_call += 1;
        progress(&report(done, &repertoire, evaluations));
        let checkpoint_due = options.checkpoint_every > 0 && done % options.checkpoint_every == 0;
        if let (Some(path), true) = (&options.checkpoint, checkpoint_due) {
            MapElitesCheckpoint {
                config: config.clone(),
                iterations_done: done,
                evaluations,
                failed_evaluations: failed,
                repertoire: repertoire.clone(),
            }
            .save(path)?;
        }
    }
    Ok(MapElitesOutcome {
        complete: done >= config.iterations,
        repertoire,
        iterations_done: done,
        evaluations,
        failed_evaluations: failed,
    })
}

/// The random stream of one phase of the run.
fn stream(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// The perturbation seed of the run's evaluation number `index`.
fn evaluation_seed(run_seed: u64, index: u64) -> u64 {
    run_seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Evaluates `genes` on `threads` threads and offers the gaits to the archive
/// in order. `first_evaluation` numbers the evaluations (each one's
/// perturbation seed). Returns how many failed.
///
/// Only a gait that can enter the archive needs its arc, and the arc fit is
/// about 6% of an evaluation's instructions (`crates/robot/README.md`), so
/// the executions run first and the arcs are fitted (in parallel too) only
/// for the gaits that beat their cell's elite as the batch started. The
/// elite can only get fitter within the batch, so every other gait would be
/// rejected whatever came before it: the archive ends as if every arc had
/// been fitted. What differs is the count of failures, which no longer
/// includes arc fits of gaits the archive would have rejected anyway.
fn offer_all(
    config: &MapElitesConfig,
    repertoire: &mut Repertoire,
    genes: &[[f64; GENE_COUNT]],
    first_evaluation: u64,
    threads: usize,
) -> Result<u64, MapElitesError> {
    let executed = parallel::map_ordered(
        genes,
        threads,
        || Ok::<_, std::convert::Infallible>(()),
        |(), i, g| {
            let seed = evaluation_seed(config.seed, first_evaluation + i as u64);
            Ok(execute_candidate(
                g,
                &config.environment,
                &config.grid,
                seed,
            ))
        },
    )
    .unwrap_or_else(|never| match never {});
    let mut failed = 0;
    let mut contenders = Vec::new();
    for result in executed {
        match result {
            // A NaN fitness goes on to `offer`, which refuses it as before.
            Some(Ok(c))
                if repertoire
                    .gait_at(c.cell)
                    .is_none_or(|elite| c.fitness > elite.fitness || c.fitness.is_nan()) =>
            {
                contenders.push(c);
            }
            Some(Ok(_)) => {} // the cell's elite is at least as fit
            Some(Err(_)) => failed += 1,
            None => {} // landed outside the grid
        }
    }
    let described = parallel::map_ordered(
        &contenders,
        threads,
        || Ok::<_, std::convert::Infallible>(()),
        |(), _, c| Ok(c.describe()),
    )
    .unwrap_or_else(|never| match never {});
    for gait in described {
        match gait {
            Ok(gait) => {
                let _: Offer = repertoire.offer(gait)?;
            }
            Err(_) => failed += 1,
        }
    }
    Ok(failed)
}

/// Where a run keeps its checkpoint by default: beside the output file.
pub fn default_checkpoint_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".checkpoint");
    out.with_file_name(name)
}

#[cfg(test)]
mod test {
    use super::*;

    /// `offer_all`, which fits arcs only for gaits that beat their cell's
    /// elite, leaves the archive as fitting every gait's arc and offering
    /// each in order does; on a 4 x 4 grid, so that the second batch lands
    /// mostly in filled cells.
    #[test]
    fn offer_all_archives_as_if_every_arc_were_fitted() {
        let mut config = MapElitesConfig::preset(Preset::Quick, 5);
        config.grid = Grid {
            cells: [4, 4],
            min: [-2.0, -2.0],
            max: [2.0, 2.0],
        };
        let mut rng = stream(5, 0);
        let batches: Vec<Vec<[f64; GENE_COUNT]>> = [12, 24]
            .iter()
            .map(|&n| {
                (0..n)
                    .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
                    .collect()
            })
            .collect();
        let mut lazy = Repertoire::empty(config.grid).unwrap();
        let mut eager = Repertoire::empty(config.grid).unwrap();
        let mut first = 0;
        let mut landed_on_an_elite = 0;
        for batch in &batches {
            assert_eq!(offer_all(&config, &mut lazy, batch, first, 2).unwrap(), 0);
            for (i, g) in batch.iter().enumerate() {
                let seed = evaluation_seed(config.seed, first + i as u64);
                if let Some(gait) = evaluate(g, &config.environment, &config.grid, seed) {
                    let gait = gait.unwrap();
                    landed_on_an_elite += usize::from(eager.gait_at(gait.cell).is_some());
                    eager.offer(gait).unwrap();
                }
            }
            first += batch.len() as u64;
            assert_eq!(lazy.gaits(), eager.gaits());
        }
        assert!(
            landed_on_an_elite >= 5,
            "{landed_on_an_elite} gaits met an elite"
        );
    }
}
