//! `colearn maze`: N episodes of each model from the same starts.

use dynamics::Repertoire;
use maze::Maze;
use planner_proc::{Planner, PlannerConfig};
use robot::Environment;

use std::fs::File;
use std::io::BufWriter;

use anyhow::{Context, Result};

use crate::episode::{EpisodeError, run_episode};
use crate::figures;
use crate::report::{self, ModelResults};

pub use learner_proc::Model;

/// One maze experiment.
#[derive(Clone, Debug)]
pub struct MazeExperiment {
    /// The environment the robot is in.
    pub environment: Environment,
    /// Models to compare, each over the same starts.
    pub models: Vec<Model>,
    /// Episodes (random starts) per model.
    pub starts: usize,
    /// Step budget per episode.
    pub max_steps: usize,
    /// Seed of the starts and of the simulator's perturbation.
    pub seed: u64,
    /// Threads running episodes side by side (the results do not depend on it).
    pub threads: usize,
    /// The adaptation systems of the mixture models (one per
    /// representation), frozen for the run.
    pub mixtures: Vec<learner_proc::MixtureInputs>,
    /// RTE's length scale and noise (rte, and dpmm-xy's new situation);
    /// the capacity is `max_steps`.
    pub rte: learner_proc::RteConfig,
    /// The planner (the default keeps this project's departures;
    /// `PlannerConfig::paper()` the paper's).
    pub planner: PlannerConfig,
    /// Models whose tables' variances are multiplied by a factor
    /// (`learner_proc::calibration`); the others' are their own.
    pub variance_scales: Vec<(Model, f64)>,
}

/// A fresh learner of `model` (its system among `mixtures`, RTE's
/// configuration `rte`), its variances times its factor in `scales` if it
/// has one there.
pub fn learner_for(
    model: Model,
    repertoire: &Repertoire,
    mixtures: &[learner_proc::MixtureInputs],
    rte: learner_proc::RteConfig,
    scales: &[(Model, f64)],
) -> Result<Box<dyn learner_proc::Learner + Send>, learner_proc::LearnError> {
    let learner = model.learner_with_rte(
        repertoire,
        crate::adaptation::mixture_for(model, mixtures),
        rte,
    )?;
    let scale = scales
        .iter()
        .find(|(m, _)| *m == model)
        .map_or(1.0, |&(_, s)| s);
    learner_proc::calibration::with_variance_scale(learner, scale)
}

/// Runs the experiment; `progress` is called after every finished episode.
pub fn run(
    experiment: &MazeExperiment,
    repertoire: &Repertoire,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<ModelResults>, EpisodeError> {
    let maze = Maze::paper();
    let planner = Planner::new(maze.clone(), experiment.planner)?;
    let plan = sim_proc::world::episode_plan(&maze, experiment.seed, experiment.starts);
    experiment
        .models
        .iter()
        .map(|&model| {
            let episodes = parallel::map_ordered(
                &plan,
                experiment.threads,
                || -> Result<_, EpisodeError> {
                    Ok(learner_for(
                        model,
                        repertoire,
                        &experiment.mixtures,
                        learner_proc::RteConfig {
                            capacity: experiment.max_steps,
                            ..experiment.rte
                        },
                        &experiment.variance_scales,
                    )?)
                },
                |learner, _, &(start, seed)| {
                    let episode = run_episode(
                        repertoire,
                        &planner,
                        learner.as_mut(),
                        &experiment.environment,
                        start,
                        experiment.max_steps,
                        seed,
                    )?;
                    progress();
                    Ok::<_, EpisodeError>((episode.record, episode.weights))
                },
            )?;
            let version = crate::adaptation::mixture_for(model, &experiment.mixtures)
                .map_or(0, |m| m.system.version);
            let (episodes, weights): (Vec<_>, Vec<_>) = episodes.into_iter().unzip();
            Ok(ModelResults {
                model: model.name().to_string(),
                episodes,
                // Numbered as the live pipeline's log numbers them.
                weights: weights
                    .into_iter()
                    .enumerate()
                    .flat_map(|(episode, steps)| {
                        steps.into_iter().enumerate().map(move |(step, weights)| {
                            learner_proc::weights_log::StepWeights {
                                episode: episode as u64,
                                step: step as u32,
                                system_version: version,
                                weights,
                            }
                        })
                    })
                    .collect(),
            })
        })
        .collect()
}

/// Writes the experiment's CSV files and figures into `out`.
pub fn write_outputs(results: &[report::ModelResults], out: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let maze = Maze::paper();
    let episodes_csv = out.join("episodes.csv");
    report::write_episodes_csv(results, &maze, BufWriter::new(File::create(&episodes_csv)?))
        .with_context(|| format!("writing {}", episodes_csv.display()))?;
    let summary_csv = out.join("summary.csv");
    report::write_summary_csv(results, &maze, BufWriter::new(File::create(&summary_csv)?))
        .with_context(|| format!("writing {}", summary_csv.display()))?;
    let steps_csv = out.join("steps.csv");
    report::write_steps_csv(results, BufWriter::new(File::create(&steps_csv)?))
        .with_context(|| format!("writing {}", steps_csv.display()))?;
    let trajectories = out.join("trajectories.png");
    figures::plot_trajectories(&maze, results, &trajectories)?;
    let progress = out.join("progress.png");
    figures::plot_progress(&maze, results, &progress)?;
    for f in [episodes_csv, summary_csv, steps_csv, trajectories, progress] {
        println!("wrote {}", f.display());
    }
    Ok(())
}
