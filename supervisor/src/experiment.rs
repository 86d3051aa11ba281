//! `colearn maze`: N episodes of each model from the same starts.

use dynamics::Repertoire;
use maze::Maze;
use planner_proc::{Planner, PlannerConfig};
use robot::Environment;

use crate::episode::{EpisodeError, run_episode};
use crate::report::ModelResults;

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
}

/// Runs the experiment; `progress` is called after every finished episode.
pub fn run(
    experiment: &MazeExperiment,
    repertoire: &Repertoire,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<ModelResults>, EpisodeError> {
    let maze = Maze::paper();
    let planner = Planner::new(maze.clone(), PlannerConfig::default())?;
    let plan = sim_proc::world::episode_plan(&maze, experiment.seed, experiment.starts);
    experiment
        .models
        .iter()
        .map(|&model| {
            let next = std::sync::atomic::AtomicUsize::new(0);
            let threads = experiment.threads.clamp(1, plan.len().max(1));
            let mut episodes = std::thread::scope(|s| {
                let workers: Vec<_> = (0..threads)
                    .map(|_| {
                        s.spawn(|| -> Result<Vec<_>, EpisodeError> {
                            let mut learner = model.learner(repertoire, experiment.max_steps)?;
                            let mut mine = Vec::new();
                            loop {
                                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                                let Some(&(start, seed)) = plan.get(i) else {
                                    return Ok(mine);
                                };
                                mine.push((
                                    i,
                                    run_episode(
                                        repertoire,
                                        &planner,
                                        learner.as_mut(),
                                        &experiment.environment,
                                        start,
                                        experiment.max_steps,
                                        seed,
                                    )?,
                                ));
                                progress();
                            }
                        })
                    })
                    .collect();
                workers
                    .into_iter()
                    .map(|w| w.join().expect("episode thread panicked"))
                    .collect::<Result<Vec<_>, _>>()
            })?
            .into_iter()
            .flatten()
            .collect::<Vec<_>>();
            episodes.sort_by_key(|(i, _)| *i);
            Ok(ModelResults {
                model: model.name().to_string(),
                episodes: episodes.into_iter().map(|(_, e)| e).collect(),
            })
        })
        .collect()
}
