//! The risk planner's variance factor per model, chosen on the validation
//! maze (`docs/method.md` item 20, whose rule was written before this
//! example first ran).
//!
//! `cargo run --release -p experiments --example risk_scale_evidence -- OFFLINE_DIR [--out DIR] [--starts N] [--threads N]`
//!
//! The first prior environments (item 19's validation environments) are
//! held out of the prior: `OUT/offline` is the offline directory with the
//! other samples only. Their episodes (Table I's counts in turn) make an
//! archive, `OUT/validation.db`, clustered over that prior into the
//! dpmm-xy system `OUT/xy.sys`. Then rte and dpmm-xy run the validation
//! maze in the damaged validation environments from the same starts: the
//! mean planner once, the risk planner with each factor of [`FACTORS`] on
//! the model's variances. Printed: Table II's measures per run (steps and
//! collisions over the episodes that reached the exit, reached) and the
//! rule's choice per model.

mod common;

use std::path::PathBuf;

use dynamics::{OfflinePaths, PriorSamples, Repertoire, Representation, artifact};
use experiments::episode::DEFAULT_MAX_STEPS;
use experiments::experiment::Model;
use experiments::report::ModelResults;
use offline::seeds::{Stage, derive};
use offline::table1::{FIRST_ROBOT, ScenarioEnvironment};
use planner_proc::{Planner, PlannerConfig};

/// The factors on the model's variances tried (item 20).
const FACTORS: [f64; 5] = [0.25, 0.5, 1.0, 2.0, 4.0];
/// Table I's episode counts, given to the validation environments in turn.
const EPISODE_COUNTS: [usize; 4] = [20, 10, 5, 15];
/// Issue 30's step constraint: at most this times the mean planner's steps.
const STEP_ALLOWANCE: f64 = 1.05;

/// One run's Table II measures.
struct Measured {
    steps: f64,
    collisions: f64,
    reached: usize,
    episodes: usize,
}

fn main() -> anyhow::Result<()> {
    let usage = "usage: risk_scale_evidence OFFLINE_DIR [--out DIR] [--starts N] [--threads N]";
    let mut args = std::env::args().skip(1);
    let dir: PathBuf = args.next().ok_or_else(|| anyhow::anyhow!(usage))?.into();
    let mut out = PathBuf::from("out/risk-scale-evidence");
    let (mut starts, mut threads) = (10_usize, parallel::default_threads());
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .ok_or_else(|| anyhow::anyhow!("{flag} needs a value\n{usage}"))?;
        let positive = || -> anyhow::Result<usize> {
            value
                .parse()
                .ok()
                .filter(|v| *v > 0)
                .ok_or_else(|| anyhow::anyhow!("{flag} needs a positive integer\n{usage}"))
        };
        match flag.as_str() {
            "--out" => out = value.clone().into(),
            "--starts" => starts = positive()?,
            "--threads" => threads = positive()?,
            _ => anyhow::bail!("unknown option {flag}\n{usage}"),
        }
    }
    let paths = OfflinePaths::in_dir(&dir);
    let kept = Repertoire::load(&paths.kept)?;
    let priors: PriorSamples = artifact::load(&paths.priors)?;
    let held_out = common::validation_environments(&priors, threads);
    let validation: Vec<_> = priors.samples[..held_out]
        .iter()
        .map(|s| s.environment)
        .collect();

    // The offline directory without the validation environments' samples.
    let derived = out.join("offline");
    std::fs::create_dir_all(&derived)?;
    let derived_paths = OfflinePaths::in_dir(&derived);
    std::fs::copy(&paths.kept, &derived_paths.kept)?;
    std::fs::copy(&paths.basis, &derived_paths.basis)?;
    let mut rest = priors.clone();
    rest.samples.drain(..held_out);
    artifact::save(&rest, &derived_paths.priors)?;

    // The validation archive and its dpmm-xy system.
    let envs: Vec<ScenarioEnvironment> = validation
        .iter()
        .enumerate()
        .map(|(e, label)| ScenarioEnvironment {
            name: format!("validation {e}").into(),
            nominal: *label,
            episodes: EPISODE_COUNTS[e % EPISODE_COUNTS.len()],
            robot: FIRST_ROBOT + e as u32,
            length: None,
        })
        .collect();
    let seed = derive(priors.seed, Stage::ClusteringValidation, &[u64::MAX]);
    let episodes = offline::table1::generate(&kept, &envs, seed, threads, &|_| {})?;
    let db = out.join("validation.db");
    let _ = std::fs::remove_file(&db);
    let mut archive = archive_proc::Archive::open(&db)?;
    archive.bind_repertoire(dynamics::RepertoireId::of(&kept), kept.len() as u32)?;
    experiments::adaptation_cli::store_labelled(&mut archive, &episodes)?;
    drop(archive);
    let system = out.join("xy.sys");
    let clustering = archive_proc::cluster_report::cluster_archive(
        &db,
        &derived,
        &archive_proc::cluster::ClusterOptions::fresh(Representation::Displacement, seed, threads),
        &system,
        &out.join("xy.report"),
    )?;
    println!(
        "validation archive: {} episodes of {held_out} environments; {}",
        episodes.len(),
        clustering.last_line()
    );
    let mixtures = experiments::adaptation_cli::mixtures_of(&derived, &[system], &[Model::DpmmXy])?;

    // The maze runs, in the damaged validation environments.
    let maze = common::validation_maze()?;
    let plan = sim_proc::world::episode_plan(&maze, priors.seed, starts);
    let damaged: Vec<usize> = (0..held_out)
        .filter(|&e| validation[e].damaged_leg.is_some())
        .collect();
    let jobs: Vec<(usize, usize)> = damaged
        .iter()
        .flat_map(|&e| (0..plan.len()).map(move |s| (e, s)))
        .collect();
    eprintln!(
        "{} damaged validation environments x {} starts, budget {DEFAULT_MAX_STEPS} steps",
        damaged.len(),
        plan.len()
    );
    let run = |model: Model, config: PlannerConfig, scale: f64| -> anyhow::Result<Measured> {
        let planner = Planner::new(maze.clone(), config)?;
        let scales = [(model, scale)];
        let records = parallel::map_ordered(
            &jobs,
            threads,
            || common::maze_learner(model, &kept, &mixtures, &scales),
            |learner, _, &(e, s)| {
                common::maze_episode(&kept, &planner, learner.as_mut(), &validation[e], plan[s])
            },
        )?;
        let r = ModelResults {
            model: model.name().to_string(),
            episodes: records,
            weights: Vec::new(),
        };
        Ok(Measured {
            steps: r.steps_to_exit().mean,
            collisions: r.collisions().mean,
            reached: r.reached(),
            episodes: r.episodes.len(),
        })
    };
    let show = |what: &str, m: &Measured| {
        println!(
            "  {what}: steps {:.2}, collisions {:.2} (over the episodes that reached), reached {}/{}",
            m.steps, m.collisions, m.reached, m.episodes
        );
    };
    for model in [Model::Rte, Model::DpmmXy] {
        println!("{}:", model.name());
        let mean = run(model, PlannerConfig::default(), 1.0)?;
        show("mean planner", &mean);
        let mut best: Option<(f64, f64)> = None;
        for c in FACTORS {
            let m = run(model, PlannerConfig::risk(), c)?;
            let qualifies = m.steps <= STEP_ALLOWANCE * mean.steps && m.reached >= mean.reached;
            show(
                &format!(
                    "risk x{c}{}",
                    if qualifies {
                        ""
                    } else {
                        " (outside the constraints)"
                    }
                ),
                &m,
            );
            let better = |(bc, bcoll): (f64, f64)| {
                m.collisions < bcoll || (m.collisions == bcoll && c.ln().abs() < bc.ln().abs())
            };
            if qualifies && best.is_none_or(better) {
                best = Some((c, m.collisions));
            }
        }
        let chosen = best.map_or(1.0, |(c, _)| c);
        println!(
            "item 20 {}: factor x{chosen}{}",
            model.name(),
            if best.is_none() {
                " (no factor met the constraints: item 15 as it is)"
            } else {
                ""
            }
        );
    }
    Ok(())
}
