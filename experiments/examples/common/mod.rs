//! What the planner's evidence examples share: the validation maze and the
//! validation environments (`docs/method.md` items 12 (b), 19 and 20).

// Each example uses part of this module.
#![allow(dead_code)]

use dynamics::{PriorSamples, Repertoire};
use experiments::episode::{DEFAULT_MAX_STEPS, EpisodeRecord, run_episode};
use experiments::experiment::{Model, learner_for};
use maze::{Maze, MazeSpec, Point, Rect};

/// Start area as the paper's (Fig. 12: 1 x 2 about the origin).
const START_HALF: [f64; 2] = [0.5, 1.0];

/// The validation maze, a Z that the paper's U is not: 12 m east in a
/// tunnel 5 m wide, a right turn into 10 m south and a left turn into 12 m
/// east to the exit, in tunnels 2.5 m wide. Fixed before the first run.
pub fn validation_maze() -> anyhow::Result<Maze> {
    let (half_first, half) = (2.5, 1.25);
    let (turn1_x, turn2_y, exit_x, back_x) = (12.0, -10.0, 24.0, -1.5);
    Ok(Maze::new(MazeSpec {
        boundary: vec![
            Point::new(back_x, -half_first),
            Point::new(turn1_x - half, -half_first),
            Point::new(turn1_x - half, turn2_y - half),
            Point::new(exit_x, turn2_y - half),
            Point::new(exit_x, turn2_y + half),
            Point::new(turn1_x + half, turn2_y + half),
            Point::new(turn1_x + half, half_first),
            Point::new(back_x, half_first),
        ],
        exit_edge: 3,
        inner_walls: Vec::new(),
        path: vec![
            Point::new(0.0, 0.0),
            Point::new(turn1_x, 0.0),
            Point::new(turn1_x, turn2_y),
            Point::new(exit_x, turn2_y),
        ],
        start_area: Rect::new(
            Point::new(-START_HALF[0], -START_HALF[1]),
            Point::new(START_HALF[0], START_HALF[1]),
        ),
    })?)
}

/// How many of the first prior environments are validation environments:
/// as many as the preset's held-out test uses (item 19's).
pub fn validation_environments(priors: &PriorSamples, threads: usize) -> usize {
    let preset = if priors.samples.len() >= offline::priors::PRIOR_ENVIRONMENTS {
        offline::Preset::Paper
    } else {
        offline::Preset::Quick
    };
    offline::OfflineSettings::preset(preset, priors.seed, threads)
        .heldout_environments
        .min(priors.samples.len())
}

/// A fresh learner of `model` as the maze experiments make it (RTE's
/// defaults, its capacity Table II's step budget), its variances times its
/// factor in `scales` if it has one there.
pub fn maze_learner(
    model: Model,
    kept: &Repertoire,
    mixtures: &[learner_proc::MixtureInputs],
    scales: &[(Model, f64)],
) -> anyhow::Result<Box<dyn learner_proc::Learner + Send>> {
    Ok(learner_for(
        model,
        kept,
        mixtures,
        learner_proc::RteConfig {
            capacity: DEFAULT_MAX_STEPS,
            ..learner_proc::RteConfig::default()
        },
        scales,
    )?)
}

/// One episode of `learner` with `planner` in the environment `label`,
/// from `start` with its simulator `seed` (a plan's entry), in Table II's
/// step budget.
pub fn maze_episode(
    kept: &Repertoire,
    planner: &planner_proc::Planner,
    learner: &mut dyn learner_proc::Learner,
    label: &dynamics::EnvironmentLabel,
    (start, seed): (maze::Pose, u64),
) -> anyhow::Result<EpisodeRecord> {
    let environment = robot::Environment::of_label(label);
    Ok(run_episode(
        kept,
        planner,
        learner,
        &environment,
        start,
        DEFAULT_MAX_STEPS,
        seed,
    )?
    .record)
}
