//! `colearn experiment table2`: Table II of the paper (Sec. VI-C) and Fig.
//! 18: in each of Table I's environments (nominal damage, friction and
//! torque), every model navigates the maze from the same random starts
//! (uniform in the start area, heading from N(0, 30 deg)), in process on
//! all cores, with the adaptation systems frozen; or, with `--live`, each
//! model through the live multi-process pipeline (`colearn run`), which
//! gives the same episodes. Every measure is over the episodes that reached
//! the exit, their count beside it, with each model's ratio to rte and the
//! paper's figures alongside. With several planners (`--planner
//! colearn,risk`), one Table II per planner from the same starts, and their
//! comparison ([`crate::planners`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dynamics::Scenario;
use dynamics::table1::ScenarioEnvironment;
use dynamics::{OfflinePaths, Repertoire};
use learner_proc::Model;
use maze::Maze;
pub use planner_proc::PlannerKind;
use sim_proc::world::DEFAULT_MAX_STEPS;

use crate::experiment::{self, MazeExperiment};
pub use crate::report::EnvironmentResults;
use crate::report::{MeanStd, ModelResults};

/// Sec. VI-C: "we randomly initialize the robot 100 times".
pub const STARTS: usize = 100;

/// Table II of the paper, per environment (env 1-4): steps to reach the
/// exit, collisions, travelled distance and prediction RMSE, each for
/// (dpmm-xy, dpmm-arc, rte).
pub const PAPER: [[[f64; 3]; 4]; 4] = [
    [
        [21.5, 21.04, 24.23],
        [3.64, 3.35, 5.06],
        [57.459, 57.262, 57.447],
        [0.759, 0.849, 1.048],
    ],
    [
        [23.52, 32.21, 37.61],
        [2.24, 6.41, 4.29],
        [57.669, 58.077, 59.833],
        [0.800, 1.059, 1.618],
    ],
    [
        [25.99, 28.42, 40.8],
        [2.72, 4.6, 3.73],
        [57.754, 57.546, 60.921],
        [1.122, 1.162, 1.479],
    ],
    [
        [22.13, 22.93, 33.38],
        [1.31, 2.07, 2.91],
        [56.822, 57.683, 58.4387],
        [0.709, 0.678, 1.346],
    ],
];

/// The options of `colearn experiment table2`.
#[derive(clap::Args, Clone, Debug)]
pub struct Table2Args {
    /// The offline directory (kept repertoire, basis, priors).
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// An adaptation system (from `archive-proc cluster`), one per
    /// representation the models need: `--system XY.sys --system ARC.sys`.
    #[arg(long = "system", value_name = "SYSTEM")]
    pub systems: Vec<PathBuf>,
    /// Models compared, comma-separated, each over the same starts.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "dpmm-xy,dpmm-arc,rte,none"
    )]
    pub models: Vec<Model>,
    /// The scenario's environments to run, by number (1 for its first),
    /// comma-separated (default: all of them).
    #[arg(long, value_delimiter = ',')]
    pub environments: Vec<usize>,
    /// Random starts per environment (Sec. VI-C: 100).
    #[arg(long, default_value_t = STARTS)]
    pub starts: usize,
    /// Step budget per episode.
    #[arg(long, default_value_t = DEFAULT_MAX_STEPS)]
    pub max_steps: usize,
    /// Seed of the starts and of the simulator's perturbation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads of the in-process run (default: all cores); the results do
    /// not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory of table2.md, table2.csv, fig18.png and each environment's
    /// episodes, steps and figures.
    #[arg(long, default_value = "out/table2")]
    pub out: PathBuf,
    /// RTE's length scale, metres of simulated displacement (rte, and
    /// dpmm-xy's new situation; in process only).
    #[arg(long, default_value_t = learner_proc::RteConfig::default().length_scale)]
    pub rte_length_scale: f64,
    /// RTE's observation noise variance, m^2 (in process only).
    #[arg(long, default_value_t = learner_proc::RteConfig::default().noise_variance)]
    pub rte_noise: f64,
    /// The planners, comma-separated: colearn's (each gait's path tested
    /// as the arc of its predicted turn, a collision seen from the pose
    /// remembered), the paper's (chords, no memory: the ablation of the two
    /// departures), risk (colearn's with the collision term in expectation
    /// over the model's variances, dpmm-xy's times 2, docs/method.md item
    /// 20; not for none). Several: one Table II
    /// each under OUT/PLANNER from the same starts, and their comparison
    /// (planners.md, .csv, collisions-steps.png) in OUT.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "colearn")]
    pub planner: Vec<PlannerKind>,
    /// Run every model through the live pipeline (simulator, learner,
    /// planner and archive processes over iceoryx2, one run per model and
    /// environment, one episode after another) instead of in process: the
    /// same episodes, slower.
    #[arg(long)]
    pub live: bool,
    /// The environments (a scenario file, `colearn scenario`; default
    /// Table I's). The paper's column is shown for Table I only.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Multiply each model's table variances by the factor that calibrates
    /// them on the offline directory's prior environments (the learner
    /// adapted through each one's interactions; `learner_proc::calibration`,
    /// docs/method.md item 17), before any maze episode; the factors go to
    /// OUT/variance-calibration.md. Only the risk planner reads variances.
    /// In process only.
    #[arg(long)]
    pub calibrate_variances: bool,
}

impl Table2Args {
    /// RTE's configuration of the in-process run (its length scale and
    /// noise from the command line, the rest RTE's defaults).
    pub fn rte(&self) -> learner_proc::RteConfig {
        learner_proc::RteConfig {
            length_scale: self.rte_length_scale,
            noise_variance: self.rte_noise,
            ..learner_proc::RteConfig::default()
        }
    }
}

/// Runs `colearn experiment table2`.
pub fn run(args: &Table2Args) -> Result<()> {
    let scenario = Scenario::load_or_table1(args.scenario.as_deref())?;
    let (text, _) = run_in(args, &scenario)?;
    println!("{text}");
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The environment of Fig. 19: the scenario's second (Table I's env 2, the
/// paper's), or its only one.
fn fig19_environment(scenario: &Scenario) -> usize {
    1.min(scenario.environments.len() - 1)
}

/// Table II in `scenario`'s environments, its files in `args.out`
/// (`args.scenario` is not read); returns the table's text and every
/// environment's results. With several planners, each planner's Table II in
/// `args.out/PLANNER` and their comparison in `args.out`; the text is the
/// comparison's, the results the first planner's.
pub fn run_in(args: &Table2Args, scenario: &Scenario) -> Result<(String, Vec<EnvironmentResults>)> {
    anyhow::ensure!(!args.planner.is_empty(), "--planner: name at least one");
    let repeated = |(i, p): (usize, &PlannerKind)| args.planner[..i].contains(p);
    anyhow::ensure!(
        !args.planner.iter().enumerate().any(repeated),
        "--planner: each planner once"
    );
    if args.planner.contains(&PlannerKind::Risk) && args.models.contains(&Model::None) {
        anyhow::bail!(
            "--planner risk plans with the model's variances, and none has no model: leave none out of --models"
        );
    }
    anyhow::ensure!(
        !(args.live && args.calibrate_variances),
        "--calibrate-variances is for the in-process run: the live learner reports its own variances"
    );
    let scales = if args.calibrate_variances {
        calibrated_scales(args)?
    } else {
        Vec::new()
    };
    // (Live, the supervisor gives the learner processes the same factors.)
    let scales_of =
        |planner: PlannerKind| planner_scales(planner, args.calibrate_variances, &scales);
    if let [planner] = args.planner[..] {
        return run_planner(args, scenario, planner, &scales_of(planner), &args.out);
    }
    let mut per_planner = Vec::with_capacity(args.planner.len());
    for &planner in &args.planner {
        progress::line(&format!("Table II with the {} planner", planner.name()));
        let (_, all) = run_planner(
            args,
            scenario,
            planner,
            &scales_of(planner),
            &args.out.join(planner.name()),
        )?;
        per_planner.push((planner, all));
    }
    let text = crate::planners::write(&per_planner, &Maze::paper(), &args.out)?;
    let first = per_planner.swap_remove(0).1;
    Ok((text, first))
}

/// The variance factors `planner`'s learners run with: the risk planner
/// prices gaits by the variances at the method's factors
/// ([`learner_proc::calibration::RISK_VARIANCE_FACTORS`], item 20) unless
/// the run calibrates its own (`calibrated`, then `scales`); the other
/// planners read no variance and get `scales`.
fn planner_scales(
    planner: PlannerKind,
    calibrated: bool,
    scales: &[(Model, f64)],
) -> Vec<(Model, f64)> {
    if planner == PlannerKind::Risk && !calibrated {
        learner_proc::calibration::RISK_VARIANCE_FACTORS.to_vec()
    } else {
        scales.to_vec()
    }
}

/// Each model's variance factor, calibrated on the prior environments of
/// `args.offline` ([`learner_proc::calibration::calibrate`]), written with
/// its prediction count and uncalibrated mean to
/// `OUT/variance-calibration.md`.
fn calibrated_scales(args: &Table2Args) -> Result<Vec<(Model, f64)>> {
    let paths = OfflinePaths::in_dir(&args.offline);
    let kept = Repertoire::load(&paths.kept)
        .with_context(|| format!("reading the kept repertoire {}", paths.kept.display()))?;
    let baselines = kept.baselines()?;
    let priors: dynamics::PriorSamples = dynamics::artifact::load(&paths.priors)?;
    let longest = priors
        .samples
        .iter()
        .map(|s| s.interactions.len())
        .max()
        .unwrap_or(0);
    let mixtures = crate::adaptation_cli::mixtures_of(&args.offline, &args.systems, &args.models)?;
    let mut text = format!(
        "Variance calibration on {} prior environments of {} (up to {longest} interactions each, one episode per environment): the factor c of mean(r^2 / (c v + s^2)) = 1, r the executed gait's error, v the model's variance, s^2 the gait's execution scatter.\n\n| model | predictions | mean r^2 / (v + s^2) before | factor |\n|---|---|---|---|\n",
        priors.samples.len(),
        args.offline.display()
    );
    let mut scales = Vec::new();
    for &model in args.models.iter().filter(|&&m| m != Model::None) {
        let mut learner = model.learner_with_rte(
            &kept,
            crate::adaptation::mixture_for(model, &mixtures),
            learner_proc::RteConfig {
                capacity: longest.max(1),
                ..args.rte()
            },
        )?;
        let c = learner_proc::calibration::calibrate(
            learner.as_mut(),
            priors.samples.iter().map(|s| s.interactions.as_slice()),
            &baselines,
        )
        .with_context(|| format!("calibrating {}'s variances", model.name()))?;
        progress::line(&format!(
            "variance calibration: {} x{:.4} (mean r^2 / (v + s^2) {:.3} before, {} predictions)",
            model.name(),
            c.scale,
            c.uncalibrated,
            c.residuals
        ));
        text.push_str(&format!(
            "| {} | {} | {:.3} | {:.4} |\n",
            model.name(),
            c.residuals,
            c.uncalibrated,
            c.scale
        ));
        scales.push((model, c.scale));
    }
    std::fs::create_dir_all(&args.out)?;
    std::fs::write(args.out.join("variance-calibration.md"), text)?;
    Ok(scales)
}

/// Table II with one planner (variances scaled by `scales`), its files in
/// `out`.
fn run_planner(
    args: &Table2Args,
    scenario: &Scenario,
    planner: PlannerKind,
    scales: &[(Model, f64)],
    out: &Path,
) -> Result<(String, Vec<EnvironmentResults>)> {
    let paths = OfflinePaths::in_dir(&args.offline);
    let kept = Repertoire::load(&paths.kept)
        .with_context(|| format!("reading the kept repertoire {}", paths.kept.display()))?;
    let mixtures = crate::adaptation_cli::mixtures_of(&args.offline, &args.systems, &args.models)?;
    let threads = args.threads.unwrap_or_else(parallel::default_threads);
    let maze = Maze::paper();
    let default = learner_proc::RteConfig::default();
    anyhow::ensure!(
        !args.live
            || (args.rte_length_scale == default.length_scale
                && args.rte_noise == default.noise_variance),
        "--rte-length-scale and --rte-noise are for the in-process run: the live learner uses RTE's defaults"
    );
    let count = scenario.environments.len();
    if let Some(bad) = args.environments.iter().find(|&&k| k == 0 || k > count) {
        anyhow::bail!(
            "--environments: {bad} is not one of {}'s 1 to {count}",
            crate::adaptation_cli::title_of(scenario)
        );
    }
    let chosen: Vec<usize> = if args.environments.is_empty() {
        (1..=count).collect()
    } else {
        args.environments.clone()
    };
    let is_table1 = *scenario == Scenario::table1();
    let mut all = Vec::with_capacity(chosen.len());
    for &k in &chosen {
        let e = &scenario.environments[k - 1];
        let experiment = MazeExperiment {
            environment: robot::Environment::of_label(&e.nominal),
            models: args.models.clone(),
            starts: args.starts,
            max_steps: args.max_steps,
            seed: args.seed,
            threads,
            mixtures: mixtures.clone(),
            rte: args.rte(),
            planner: planner.config(),
            variance_scales: scales.to_vec(),
        };
        let dir = out.join(e.name.replace(' ', "-"));
        let results = if args.live {
            live(args, planner, e, &kept, &mixtures, &dir)?
        } else {
            let bar = offline::chain::bar(&e.name, (args.models.len() * args.starts) as u64);
            let results = experiment::run(&experiment, &kept, &|| bar.inc(1))?;
            bar.finish();
            results
        };
        experiment::write_outputs(&results, &dir)?;
        all.push(EnvironmentResults {
            name: e.name.to_string(),
            paper_row: is_table1.then_some(k - 1),
            damaged: e.nominal.damaged_leg.is_some(),
            results,
        });
    }
    let fig19_env = fig19_environment(scenario);
    if chosen.contains(&(fig19_env + 1)) {
        let path = out.join("fig19.png");
        fig19(
            args,
            planner,
            scales,
            &scenario.environments[fig19_env],
            &kept,
            &mixtures,
            &maze,
            &path,
        )?;
        progress::line(&format!("wrote {}", path.display()));
    }
    let mut text = markdown(&all, &maze, args, planner);
    if !scales.is_empty() {
        let factors: Vec<String> = scales
            .iter()
            .map(|(m, c)| format!("{} x{c:.4}", m.name()))
            .collect();
        text.push_str(&if args.calibrate_variances {
            format!(
                "\nVariances calibrated on the prior environments ({}): {}.\n",
                args.out.join("variance-calibration.md").display(),
                factors.join(", ")
            )
        } else {
            format!(
                "\nVariances at the risk planner's factors (docs/method.md item 20, chosen on a validation maze): {}.\n",
                factors.join(", ")
            )
        });
    }
    std::fs::write(out.join("table2.md"), &text)?;
    write_csv(&all, &maze, &out.join("table2.csv"))?;
    crate::figures::plot_effective_distance(&maze, &all, &out.join("fig18.png"))?;
    Ok((text, all))
}

/// Every model's episodes in environment `e` through the live pipeline, one
/// `colearn run` each (its records, logs and archive under `dir/live-MODEL`).
fn live(
    args: &Table2Args,
    planner: PlannerKind,
    e: &dynamics::table1::ScenarioEnvironment,
    kept: &Repertoire,
    mixtures: &[learner_proc::MixtureInputs],
    dir: &std::path::Path,
) -> Result<Vec<ModelResults>> {
    let paths = OfflinePaths::in_dir(&args.offline);
    let environment =
        sim_proc::cli::EnvironmentArgs::of(&robot::Environment::of_label(&e.nominal), args.seed);
    args.models
        .iter()
        .map(|&model| {
            // The system file of the model's representation (the mixtures
            // are in the order of --system).
            let system = model.representation().and_then(|r| {
                mixtures
                    .iter()
                    .position(|m| m.system.representation == r)
                    .map(|i| args.systems[i].clone())
            });
            let out = dir.join(format!("live-{}", model.name()));
            progress::line(&format!(
                "{}: {} live ({} starts)",
                e.name,
                model.name(),
                args.starts
            ));
            let (episodes, _) = supervisor::live::run(&supervisor::live::LiveRun {
                repertoire: paths.kept.clone(),
                gaits: kept.len(),
                environment,
                model,
                mixture: system.map(|s| supervisor::live::MixtureFiles {
                    offline: args.offline.clone(),
                    system: Some(s),
                }),
                starts: args.starts,
                max_steps: args.max_steps,
                robot: 1,
                archive: supervisor::live::ArchiveChoice::Own(out.join("archive.db")),
                namespace: format!(
                    "colearn-table2-{}-{}-{}",
                    std::process::id(),
                    e.robot,
                    model.name()
                ),
                out,
                timeout: LIVE_TIMEOUT_BASE + LIVE_TIMEOUT_PER_EPISODE * args.starts as u32,
                kills: Vec::new(),
                swaps: Vec::new(),
                placement: supervisor::live::PlacementChoice::One.resolve(),
                planner,
                network: None,
            })?;
            Ok(ModelResults {
                model: model.name().to_string(),
                episodes,
                weights: Vec::new(),
            })
        })
        .collect()
}

/// A live run fails after this long, plus [`LIVE_TIMEOUT_PER_EPISODE`] per
/// episode (an episode takes about a second on 2 cores).
const LIVE_TIMEOUT_BASE: std::time::Duration = std::time::Duration::from_secs(120);
/// See [`LIVE_TIMEOUT_BASE`].
const LIVE_TIMEOUT_PER_EPISODE: std::time::Duration = std::time::Duration::from_secs(30);

/// Fig. 19: every model's episode in `env` (Table I's env 2) from the
/// centre of the start area, heading 0 (in process), its colliding moves
/// dashed and faint.
#[allow(clippy::too_many_arguments)]
fn fig19(
    args: &Table2Args,
    planner: PlannerKind,
    scales: &[(Model, f64)],
    env: &ScenarioEnvironment,
    kept: &Repertoire,
    mixtures: &[learner_proc::MixtureInputs],
    maze: &Maze,
    out: &std::path::Path,
) -> Result<()> {
    let environment = robot::Environment::of_label(&env.nominal);
    let planner = planner_proc::Planner::new(maze.clone(), planner.config())?;
    let centre = maze.start_area().centre();
    let start = maze::Pose::new(centre.x, centre.y, 0.0);
    let results = args
        .models
        .iter()
        .map(|&model| -> Result<ModelResults> {
            let mut learner = crate::experiment::learner_for(
                model,
                kept,
                mixtures,
                learner_proc::RteConfig {
                    capacity: args.max_steps,
                    ..args.rte()
                },
                scales,
            )?;
            let episode = crate::episode::run_episode(
                kept,
                &planner,
                learner.as_mut(),
                &environment,
                start,
                args.max_steps,
                args.seed,
            )?
            .record;
            Ok(ModelResults {
                model: model.name().to_string(),
                episodes: vec![episode],
                weights: Vec::new(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    crate::figures::plot_first_episodes(
        maze,
        &results,
        "Env 2 from the centre of the start area, heading 0 (Fig. 19)",
        out,
    )
}

/// Table II's measures in its order (the order of [`PAPER`]'s rows), each
/// with the decimals it is shown with.
pub(crate) const MEASURES: [(&str, usize); 4] = [
    ("steps to reach the exit", 2),
    ("collisions", 2),
    ("distance travelled to the exit", 3),
    ("prediction error (RMSE)", 3),
];

/// Measure `i` of [`MEASURES`] over `r`'s episodes that reached the exit.
pub(crate) fn measure(r: &ModelResults, maze: &Maze, i: usize) -> MeanStd {
    match i {
        0 => r.steps_to_exit(),
        1 => r.collisions(),
        2 => r.travelled(maze),
        _ => r.prediction_rmse(),
    }
}

/// The paper's column of `model` (None for a model it did not run).
fn paper_column(model: &str) -> Option<usize> {
    ["dpmm-xy", "dpmm-arc", "rte"]
        .iter()
        .position(|m| *m == model)
}

/// Table II as markdown: per environment and measure, each model's mean ±
/// std over the episodes that reached the exit (n / N), its ratio to rte,
/// and the paper's.
pub fn markdown(
    all: &[EnvironmentResults],
    maze: &Maze,
    args: &Table2Args,
    planner: PlannerKind,
) -> String {
    let models: Vec<&str> = all
        .first()
        .map(|e| e.results.iter().map(|r| r.model.as_str()).collect())
        .unwrap_or_default();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Table II: {} starts per environment, seed {}, budget {} steps, {} planner, RTE {} m and {} m^2; every measure over the episodes that reached the exit (n / N); ratio: to rte's mean; paper: dpmm-xy / dpmm-arc / rte.\n",
        args.starts,
        args.seed,
        args.max_steps,
        planner.name(),
        args.rte_length_scale,
        args.rte_noise
    );
    let _ = write!(out, "| environment | measure |");
    for m in &models {
        let _ = write!(out, " {m} |");
    }
    for m in models.iter().filter(|m| **m != "rte") {
        let _ = write!(out, " {m} / rte |");
    }
    let _ = writeln!(out, " paper |");
    let columns = 3 + models.len() + models.iter().filter(|m| **m != "rte").count();
    let _ = writeln!(out, "{}", "|---".repeat(columns) + "|");
    for env in all {
        let paper_row = env.paper_row;
        let rte = env.results.iter().find(|r| r.model == "rte");
        for (i, (name, d)) in MEASURES.iter().enumerate() {
            let _ = write!(out, "| {} | {name} |", env.name);
            for r in &env.results {
                let (m, d) = (measure(r, maze, i), *d);
                let cell = if m.count == 0 {
                    "-".to_string()
                } else {
                    format!("{:.*} ± {:.*}", d, m.mean, d, m.std)
                };
                let _ = write!(out, " {cell} ({} / {}) |", r.reached(), r.episodes.len());
            }
            let base = rte.map(|r| measure(r, maze, i).mean);
            for r in env.results.iter().filter(|r| r.model != "rte") {
                let m = measure(r, maze, i).mean;
                match base.filter(|b| *b != 0.0 && b.is_finite() && m.is_finite()) {
                    Some(b) => {
                        let paper = paper_column(&r.model)
                            .zip(paper_row.filter(|&k| k < PAPER.len()))
                            .map(|(c, k)| PAPER[k][i][c] / PAPER[k][i][2]);
                        let _ = match paper {
                            Some(p) => write!(out, " {:.2} (paper {p:.2}) |", m / b),
                            None => write!(out, " {:.2} |", m / b),
                        };
                    }
                    None => {
                        let _ = write!(out, " - |");
                    }
                }
            }
            let paper = paper_row
                .and_then(|k| PAPER.get(k))
                .map(|p| format!("{} / {} / {}", p[i][0], p[i][1], p[i][2]))
                .unwrap_or_default();
            let _ = writeln!(out, " {paper} |");
        }
    }
    out
}

/// Table II as CSV: environment, model, measure, mean, std, reached,
/// episodes.
fn write_csv(all: &[EnvironmentResults], maze: &Maze, path: &std::path::Path) -> Result<()> {
    let mut text = String::from("environment,model,measure,mean,std,reached,episodes\n");
    for env in all {
        for r in &env.results {
            for (i, (name, _)) in MEASURES.iter().enumerate() {
                let m = measure(r, maze, i);
                let _ = writeln!(
                    text,
                    "{},{},{name},{},{},{},{}",
                    env.name,
                    r.model,
                    m.mean,
                    m.std,
                    r.reached(),
                    r.episodes.len()
                );
            }
        }
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::reached_after as episodes;

    #[test]
    fn the_risk_planner_runs_at_the_methods_variance_factors_unless_calibrated() {
        let calibrated = [(Model::Rte, 1.24), (Model::DpmmXy, 3.59)];
        let risk = planner_scales(PlannerKind::Risk, false, &[]);
        assert_eq!(risk, vec![(Model::DpmmXy, 2.0)]);
        assert_eq!(
            planner_scales(PlannerKind::Risk, true, &calibrated),
            calibrated.to_vec()
        );
        // The mean planners read no variance: nothing is imposed on them.
        assert!(planner_scales(PlannerKind::Colearn, false, &[]).is_empty());
        assert!(planner_scales(PlannerKind::Paper, false, &[]).is_empty());
    }

    #[test]
    fn every_cell_is_over_the_episodes_that_reached_the_exit_with_its_ratio_to_rte() {
        let all = vec![EnvironmentResults {
            name: "env 1".into(),
            paper_row: Some(0),
            damaged: false,
            results: vec![
                episodes("dpmm-xy", &[Some(20), None]),
                episodes("rte", &[Some(40), Some(50)]),
            ],
        }];
        let args = Table2Args {
            offline: PathBuf::new(),
            systems: Vec::new(),
            models: vec![Model::DpmmXy, Model::Rte],
            environments: vec![1],
            starts: 2,
            max_steps: 100,
            seed: 1,
            threads: None,
            out: PathBuf::new(),
            live: false,
            rte_length_scale: 1.0,
            rte_noise: 0.01,
            planner: vec![PlannerKind::Colearn],
            scenario: None,
            calibrate_variances: false,
        };
        let text = markdown(&all, &Maze::paper(), &args, PlannerKind::Colearn);
        let steps = text
            .lines()
            .find(|l| l.contains("steps to reach the exit"))
            .unwrap();
        assert!(steps.contains("20.00 ± 0.00 (1 / 2)"), "{steps}");
        assert!(steps.contains("45.00 ± 7.07 (2 / 2)"), "{steps}");
        // 20 / 45, and the paper's 21.5 / 24.23.
        assert!(steps.contains("0.44 (paper 0.89)"), "{steps}");
        assert!(steps.contains("21.5 / 21.04 / 24.23"), "{steps}");
        // The risk planner with a model that has no variances, or a planner
        // named twice, is refused before anything runs.
        let refused = |models: Vec<Model>, planner: Vec<PlannerKind>| {
            let args = Table2Args {
                models,
                planner,
                ..args.clone()
            };
            run_in(&args, &Scenario::table1()).unwrap_err().to_string()
        };
        let e = refused(vec![Model::Rte, Model::None], vec![PlannerKind::Risk]);
        assert!(e.contains("leave none out"), "{e}");
        let e = refused(vec![Model::Rte], vec![PlannerKind::Risk, PlannerKind::Risk]);
        assert!(e.contains("each planner once"), "{e}");
        let live_calibrated = Table2Args {
            live: true,
            calibrate_variances: true,
            ..args.clone()
        };
        let e = run_in(&live_calibrated, &Scenario::table1())
            .unwrap_err()
            .to_string();
        assert!(e.contains("in-process run"), "{e}");
    }
}
