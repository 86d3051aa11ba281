//! Does the planner's memory of collisions (a gait seen to collide from the
//! current pose counts as colliding) help? The offline evidence for
//! `docs/method.md` item 12 (b); its rule is written there, before the
//! first run. It reads the prior environments and a maze of its own (not
//! the paper's, which is a test set).
//!
//! `cargo run --release -p experiments --example collision_memory_evidence -- OFFLINE_DIR [--starts N] [--threads N]`
//!
//! RTE runs from the same starts in each validation environment (the first
//! prior environments, as many as the preset's held-out test uses: item
//! 19's) with the project's planner, once with the memory and once
//! without it (the arcs of item 12 (a) in both). Printed: per variant the
//! mean steps (a failed episode counted at the budget), reached and
//! collisions, and the rule's verdict.

mod common;

use dynamics::{OfflinePaths, PriorSamples, Repertoire, artifact};
use experiments::episode::{DEFAULT_MAX_STEPS, EpisodeRecord};
use experiments::experiment::Model;
use planner_proc::{Planner, PlannerConfig};

fn main() -> anyhow::Result<()> {
    let usage = "usage: collision_memory_evidence OFFLINE_DIR [--starts N] [--threads N]";
    let mut args = std::env::args().skip(1);
    let dir: std::path::PathBuf = args.next().ok_or_else(|| anyhow::anyhow!(usage))?.into();
    let (mut starts, mut threads) = (10_usize, parallel::default_threads());
    while let Some(flag) = args.next() {
        let value: usize = args
            .next()
            .and_then(|v| v.parse().ok())
            .filter(|v| *v > 0)
            .ok_or_else(|| anyhow::anyhow!("{flag} needs a positive integer\n{usage}"))?;
        match flag.as_str() {
            "--starts" => starts = value,
            "--threads" => threads = value,
            _ => anyhow::bail!("unknown option {flag}\n{usage}"),
        }
    }
    let paths = OfflinePaths::in_dir(&dir);
    let kept = Repertoire::load(&paths.kept)?;
    let priors: PriorSamples = artifact::load(&paths.priors)?;
    let held_out = common::validation_environments(&priors, threads);
    let maze = common::validation_maze()?;
    let max_steps = DEFAULT_MAX_STEPS;
    let plan = sim_proc::world::episode_plan(&maze, priors.seed, starts);
    let jobs: Vec<(usize, usize)> = (0..held_out)
        .flat_map(|e| (0..plan.len()).map(move |s| (e, s)))
        .collect();
    eprintln!(
        "{held_out} validation environments x {} starts, RTE, budget {max_steps} steps",
        plan.len()
    );
    let mut scores = Vec::new();
    for remember in [true, false] {
        let planner = Planner::new(
            maze.clone(),
            PlannerConfig {
                remember_collisions: remember,
                ..PlannerConfig::default()
            },
        )?;
        let records: Vec<EpisodeRecord> = parallel::map_ordered(
            &jobs,
            threads,
            || common::maze_learner(Model::Rte, &kept, &[], &[]),
            |learner, _, &(e, s)| {
                common::maze_episode(
                    &kept,
                    &planner,
                    learner.as_mut(),
                    &priors.samples[e].environment,
                    plan[s],
                )
            },
        )?;
        let steps: Vec<f64> = records
            .iter()
            .map(|r| r.steps_to_exit.unwrap_or(max_steps) as f64)
            .collect();
        let mean = steps.iter().sum::<f64>() / steps.len() as f64;
        let reached = records.iter().filter(|r| r.steps_to_exit.is_some()).count();
        let collisions: usize = records.iter().map(EpisodeRecord::collisions).sum();
        println!(
            "memory {}: mean steps {mean:.2} (a failure at {max_steps}), reached {reached}/{}, collisions {collisions} ({:.2} per episode)",
            if remember { "on " } else { "off" },
            records.len(),
            collisions as f64 / records.len() as f64
        );
        scores.push((mean, steps));
    }
    let (with, without) = (&scores[0], &scores[1]);
    let d: Vec<f64> = with.1.iter().zip(&without.1).map(|(a, b)| a - b).collect();
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let se = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0) / n).sqrt();
    println!(
        "item 12 (b): mean steps with the memory {:.2}, without {:.2}, paired difference {m:.2} +- {se:.2} (s.e.) -> {}",
        with.0,
        without.0,
        if with.0 <= without.0 {
            "the memory is kept"
        } else {
            "the memory is turned off"
        }
    );
    Ok(())
}
