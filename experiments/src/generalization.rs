//! `colearn experiment generalization`: every headline result over many
//! random scenarios ([`dynamics::Scenario::draw`]), so that none rests on
//! the four environments the method's choices were looked at on. For each
//! scenario: its labelled archive, both clusterings, the dynamics
//! experiment and the maze (the same starts for every model); then the
//! distribution over scenarios (median, quartiles, worst, a bootstrap 95%
//! interval of the median) of each measure, with Table I's own row beside
//! it, and the variability of one scenario over sampler and start seeds.
//!
//! Resumable per scenario: each scenario's measures are kept in its folder
//! (`scenario-K/measures.json`) under a `progress::stages` marker of the
//! settings, so a rerun redoes only the scenarios not finished.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use archive_proc::cluster::ClusterOptions;
use archive_proc::cluster_report::ArchiveClustering;
use dynamics::{AdaptationSystem, Representation, Scenario};
use learner_proc::Model;
use plotters::prelude::*;
use progress::Stages;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adaptation::AdaptationResults;
use crate::adaptation_cli::{DynamicsArgs, clusters_of_robot};
use crate::report::EnvironmentResults;
use crate::table2::{PlannerKind, Table2Args};
use figure::Drawn;

/// The models compared: the two mixtures against RTE (the paper's
/// baseline).
const MODELS: [Model; 3] = [Model::DpmmXy, Model::DpmmArc, Model::Rte];
/// The steps at which the prediction error is reported.
pub const ERROR_STEPS: [usize; 3] = [1, 5, 20];
/// The step of the own-cluster weight.
pub const OWN_WEIGHT_STEP: usize = 5;
/// The step of the unseen environment's new-situation weight.
pub const NEW_WEIGHT_STEP: usize = 20;
/// Bootstrap resamples of a median's interval.
pub const BOOTSTRAP: usize = 2000;
/// Environments of a drawn scenario (Table I's count).
pub const DRAWN_ENVIRONMENTS: usize = 4;

/// The options of `colearn experiment generalization`.
#[derive(clap::Args, Clone, Debug)]
pub struct GeneralizationArgs {
    /// The offline directory (kept repertoire, basis, priors): the method
    /// as frozen there, the same for every scenario.
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// Random scenarios (`colearn scenario draw` with seeds derived from
    /// --seed).
    #[arg(long, default_value_t = 20)]
    pub scenarios: usize,
    /// Seed of the scenarios, their archives, the samplers and the starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Maze starts per environment (the same for every model).
    #[arg(long, default_value_t = 20)]
    pub starts: usize,
    /// Repetitions of the dynamics experiment per environment.
    #[arg(long, default_value_t = 20)]
    pub repetitions: usize,
    /// Seeds of one scenario's variability: its archive clustered with this
    /// many sampler seeds and its maze run from this many start seeds (0:
    /// not measured).
    #[arg(long, default_value_t = 3)]
    pub variability: usize,
    /// Threads (default: all cores); no result depends on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder of generalization.md, .csv, .png and one folder per scenario.
    #[arg(long, default_value = "out/generalization")]
    pub out: PathBuf,
}

/// A clustering against the episodes' labels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterScore {
    /// Clusters found.
    pub clusters: usize,
    /// Episodes misclassified (the paper's sense).
    pub misclassified: usize,
    /// Adjusted Rand index.
    pub ari: f64,
}

/// Everything measured in one scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioMeasures {
    /// The scenario's name.
    pub scenario: String,
    /// Its episodes.
    pub episodes: usize,
    /// The xy clustering.
    pub xy: ClusterScore,
    /// The arc clustering.
    pub arc: ClusterScore,
    /// Per model, the mean prediction error (m^2) over the scenario's
    /// environments at [`ERROR_STEPS`].
    pub errors: Vec<(String, [f64; 3])>,
    /// Per mixture model, the mean weight of each environment's own
    /// clusters at [`OWN_WEIGHT_STEP`], averaged over the environments.
    pub own_weight: Vec<(String, f64)>,
    /// Per mixture model, the unseen environment's weight on the new
    /// situation at [`NEW_WEIGHT_STEP`].
    pub new_weight: Vec<(String, f64)>,
    /// Per environment, its damage and, per model, mean steps and
    /// collisions over the episodes that reached the exit, and how many
    /// did.
    pub maze: Vec<MazeRow>,
}

/// One environment's maze results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MazeRow {
    /// The environment.
    pub environment: String,
    /// Whether a leg is damaged.
    pub damaged: bool,
    /// Per model: (name, mean steps, mean collisions, reached, episodes).
    pub models: Vec<(String, f64, f64, usize, usize)>,
}

impl MazeRow {
    fn of(model: &str, row: &MazeRow) -> Option<(f64, f64, usize, usize)> {
        row.models
            .iter()
            .find(|m| m.0 == model)
            .map(|m| (m.1, m.2, m.3, m.4))
    }

    /// `model`'s mean steps (or collisions) over rte's in this environment.
    fn ratio(&self, model: &str, collisions: bool) -> Option<f64> {
        let (m, r) = (Self::of(model, self)?, Self::of("rte", self)?);
        let (a, b) = if collisions { (m.1, r.1) } else { (m.0, r.0) };
        (b > 0.0 && a.is_finite() && b.is_finite()).then(|| a / b)
    }
}

/// Runs `colearn experiment generalization`.
pub fn run(args: &GeneralizationArgs) -> Result<()> {
    anyhow::ensure!(args.scenarios > 0, "--scenarios: at least one");
    anyhow::ensure!(args.starts > 0, "--starts: at least one");
    anyhow::ensure!(args.repetitions > 0, "--repetitions: at least one");
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let scenarios: Vec<Scenario> = std::iter::once(Ok(Scenario::table1()))
        .chain((0..args.scenarios).map(|k| {
            Scenario::draw(scenario_seed(args.seed, k), DRAWN_ENVIRONMENTS)
                .map_err(anyhow::Error::msg)
        }))
        .collect::<Result<_>>()?;
    let variability_stage = usize::from(args.variability > 0);
    let mut stages = Stages::new(
        &args.out,
        "generalization",
        scenarios.len() + variability_stage,
    )?;
    let mut measured = Vec::new();
    for (k, scenario) in scenarios.iter().enumerate() {
        let dir = scenario_dir(&args.out, k);
        let file = dir.join("measures.json");
        let key = format!(
            "{} seed {} starts {} repetitions {} offline {}",
            scenario.to_toml().replace('\n', " "),
            args.seed,
            args.starts,
            args.repetitions,
            args.offline.display()
        );
        let name = if k == 0 {
            "table1".to_owned()
        } else {
            format!("scenario-{k}")
        };
        stages.run(&name, &key, &[&file], || {
            let m = measure_scenario(args, scenario, &dir)?;
            let text = serde_json::to_string_pretty(&m)?;
            std::fs::write(&file, text).with_context(|| format!("writing {}", file.display()))?;
            progress::line(&format!("{name}: {}", one_line(&m)));
            Ok(())
        })?;
        let text = std::fs::read_to_string(&file)
            .with_context(|| format!("reading {}", file.display()))?;
        measured.push(
            serde_json::from_str::<ScenarioMeasures>(&text).with_context(|| {
                format!("{}: not this version's measures; remove it", file.display())
            })?,
        );
    }
    let variability = if args.variability > 0 {
        let file = args.out.join("variability.json");
        let key = format!(
            "{} seeds {} starts {}",
            scenarios[1].to_toml().replace('\n', " "),
            args.variability,
            args.starts
        );
        stages.run("variability", &key, &[&file], || {
            let v = measure_variability(args, &scenarios[1], &scenario_dir(&args.out, 1))?;
            std::fs::write(&file, serde_json::to_string_pretty(&v)?)?;
            Ok(())
        })?;
        Some(serde_json::from_str::<Variability>(
            &std::fs::read_to_string(&file)?,
        )?)
    } else {
        None
    };
    let (table1, drawn) = measured.split_first().context("no scenario measured")?;
    let rows = summary_rows(table1, drawn, args.seed);
    let text = markdown(args, &rows, drawn, variability.as_ref());
    std::fs::write(args.out.join("generalization.md"), &text)?;
    write_csv(&args.out.join("generalization.csv"), table1, drawn)?;
    plot(&rows, &args.out.join("generalization.png"))?;
    // Its last line is the command's.
    print!("{text}");
    Ok(())
}

/// The seed of drawn scenario `k` (from 0).
pub fn scenario_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(k as u64)
}

fn scenario_dir(out: &Path, k: usize) -> PathBuf {
    if k == 0 {
        out.join("table1")
    } else {
        out.join(format!("scenario-{k}"))
    }
}

/// Builds `scenario`'s archive in `dir`, clusters it both ways and runs the
/// dynamics experiment and the maze on it.
pub fn measure_scenario(
    args: &GeneralizationArgs,
    scenario: &Scenario,
    dir: &Path,
) -> Result<ScenarioMeasures> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml())?;
    let threads = args.threads.unwrap_or_else(parallel::default_threads);
    let db = dir.join("archive.db");
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", db.display()));
    }
    crate::labelled_archive::build(&args.offline, &db, scenario, args.seed, threads)?;
    let mut systems = Vec::new();
    let mut scores = Vec::new();
    for representation in [Representation::Displacement, Representation::Arc] {
        let (path, clustering) = cluster(args, &db, dir, representation, args.seed, threads, "")?;
        scores.push(score(&clustering)?);
        systems.push(path);
    }
    let dynamics = crate::adaptation_cli::run_in(
        &DynamicsArgs {
            offline: args.offline.clone(),
            systems: systems.clone(),
            archive: None,
            models: MODELS.to_vec(),
            repetitions: args.repetitions,
            steps: *ERROR_STEPS.iter().max().unwrap_or(&20),
            seed: args.seed,
            threads: Some(threads),
            out: dir.join("dynamics"),
            scenario: None,
        },
        scenario,
    )?;
    let (_, maze) = crate::table2::run_in(&table2_args(args, &systems, dir, args.seed), scenario)?;
    Ok(ScenarioMeasures {
        scenario: scenario.name.clone(),
        episodes: scenario.episodes(),
        xy: scores[0],
        arc: scores[1],
        errors: errors(&dynamics.results, scenario),
        own_weight: own_weights(&dynamics.results, &dynamics.systems, scenario),
        new_weight: new_weights(&dynamics.results, &dynamics.systems, scenario),
        maze: maze_rows(&maze, scenario),
    })
}

fn table2_args(
    args: &GeneralizationArgs,
    systems: &[PathBuf],
    dir: &Path,
    seed: u64,
) -> Table2Args {
    Table2Args {
        offline: args.offline.clone(),
        systems: systems.to_vec(),
        models: MODELS.to_vec(),
        environments: Vec::new(),
        starts: args.starts,
        max_steps: crate::episode::DEFAULT_MAX_STEPS,
        seed,
        threads: args.threads,
        out: dir.join(format!("maze-seed-{seed}")),
        rte_length_scale: learner_proc::RteConfig::default().length_scale,
        rte_noise: learner_proc::RteConfig::default().noise_variance,
        planner: vec![PlannerKind::Colearn],
        live: false,
        scenario: None,
        calibrate_variances: false,
    }
}

/// Clusters `db` in `representation` with sampler seed `seed`; the system
/// goes to `dir/REPR{suffix}.sys`.
fn cluster(
    args: &GeneralizationArgs,
    db: &Path,
    dir: &Path,
    representation: Representation,
    seed: u64,
    threads: usize,
    suffix: &str,
) -> Result<(PathBuf, ArchiveClustering)> {
    let name = representation.short_name();
    let path = dir.join(format!("{name}{suffix}.sys"));
    let options = ClusterOptions::fresh(representation, seed, threads);
    let clustering = archive_proc::cluster_report::cluster_archive(
        db,
        &args.offline,
        &options,
        &path,
        &dir.join(format!("{name}{suffix}.report")),
    )?;
    Ok((path, clustering))
}

fn score(c: &ArchiveClustering) -> Result<ClusterScore> {
    let a = c
        .agreement
        .as_ref()
        .context("the scenario's archive has no labels")?;
    Ok(ClusterScore {
        clusters: c.clusters,
        misclassified: a.misclassified,
        ari: a.ari,
    })
}

/// Per model, the mean error over the scenario's environments at
/// [`ERROR_STEPS`].
fn errors(results: &AdaptationResults, scenario: &Scenario) -> Vec<(String, [f64; 3])> {
    MODELS
        .iter()
        .map(|m| {
            let curves: Vec<Vec<(f64, f64)>> = results
                .curves
                .iter()
                .filter(|c| c.model == m.name() && scenario.environment(&c.environment).is_some())
                .map(|c| c.summary())
                .collect();
            let at = |t: usize| {
                let v: Vec<f64> = curves
                    .iter()
                    .filter_map(|s| s.get(t).map(|x| x.0))
                    .collect();
                mean(&v)
            };
            (m.name().to_owned(), ERROR_STEPS.map(at))
        })
        .collect()
}

/// The system of `model`'s representation.
fn system_of(systems: &[AdaptationSystem], model: Model) -> Option<&AdaptationSystem> {
    systems
        .iter()
        .find(|s| Some(s.representation) == model.representation())
}

fn own_weights(
    results: &AdaptationResults,
    systems: &[AdaptationSystem],
    scenario: &Scenario,
) -> Vec<(String, f64)> {
    MODELS
        .iter()
        .filter_map(|&m| {
            let system = system_of(systems, m)?;
            let w: Vec<f64> = scenario
                .environments
                .iter()
                .map(|e| {
                    let own = clusters_of_robot(system, e.robot);
                    results
                        .weights_of(&e.name, m.name())
                        .and_then(|t| t.mean().get(OWN_WEIGHT_STEP).cloned())
                        .map_or(0.0, |step| own.iter().filter_map(|&c| step.get(c)).sum())
                })
                .collect();
            Some((m.name().to_owned(), mean(&w)))
        })
        .collect()
}

fn new_weights(
    results: &AdaptationResults,
    systems: &[AdaptationSystem],
    scenario: &Scenario,
) -> Vec<(String, f64)> {
    let Some(unseen) = &scenario.unseen else {
        return Vec::new();
    };
    MODELS
        .iter()
        .filter_map(|&m| {
            let system = system_of(systems, m)?;
            let trace = results.weights_of(&unseen.name, m.name())?;
            let w = trace
                .mean()
                .get(NEW_WEIGHT_STEP)
                .and_then(|step| step.get(system.clusters.len()).copied())?;
            Some((m.name().to_owned(), w))
        })
        .collect()
}

fn maze_rows(all: &[EnvironmentResults], scenario: &Scenario) -> Vec<MazeRow> {
    all.iter()
        .map(|e| MazeRow {
            environment: e.name.clone(),
            damaged: scenario
                .environment(&e.name)
                .is_some_and(|s| s.nominal.damaged_leg.is_some()),
            models: e
                .results
                .iter()
                .map(|r| {
                    (
                        r.model.clone(),
                        r.steps_to_exit().mean,
                        r.collisions().mean,
                        r.reached(),
                        r.episodes.len(),
                    )
                })
                .collect(),
        })
        .collect()
}

/// One scenario's variability.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variability {
    /// The scenario.
    pub scenario: String,
    /// Per sampler seed, the xy and arc clusterings.
    pub clusterings: Vec<(u64, ClusterScore, ClusterScore)>,
    /// Per start seed, the median over damaged environments of dpmm-xy's
    /// and dpmm-arc's steps over rte's.
    pub maze: Vec<(u64, f64, f64)>,
}

fn measure_variability(
    args: &GeneralizationArgs,
    scenario: &Scenario,
    dir: &Path,
) -> Result<Variability> {
    let threads = args.threads.unwrap_or_else(parallel::default_threads);
    let db = dir.join("archive.db");
    let dir = dir.join("variability");
    std::fs::create_dir_all(&dir)?;
    let seeds: Vec<u64> = (0..args.variability as u64)
        .map(|k| args.seed + k)
        .collect();
    let mut clusterings = Vec::new();
    let mut systems = Vec::new();
    for &seed in &seeds {
        let suffix = format!("-seed-{seed}");
        let (xy_path, xy) = cluster(
            args,
            &db,
            &dir,
            Representation::Displacement,
            seed,
            threads,
            &suffix,
        )?;
        let (arc_path, arc) =
            cluster(args, &db, &dir, Representation::Arc, seed, threads, &suffix)?;
        clusterings.push((seed, score(&xy)?, score(&arc)?));
        if seed == args.seed {
            systems = vec![xy_path, arc_path];
        }
    }
    let mut maze = Vec::new();
    for &seed in &seeds {
        let (_, all) = crate::table2::run_in(&table2_args(args, &systems, &dir, seed), scenario)?;
        let rows = maze_rows(&all, scenario);
        let damaged: Vec<&MazeRow> = rows.iter().filter(|r| r.damaged).collect();
        let med = |model: &str| {
            let v: Vec<f64> = damaged
                .iter()
                .filter_map(|r| r.ratio(model, false))
                .collect();
            dynamics::stats::median(&v).unwrap_or(f64::NAN)
        };
        maze.push((seed, med("dpmm-xy"), med("dpmm-arc")));
    }
    Ok(Variability {
        scenario: scenario.name.clone(),
        clusterings,
        maze,
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Which way a measure is better, for its "worst".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Better {
    Higher,
    Lower,
}

/// One measure's distribution over the drawn scenarios, and Table I's.
#[derive(Clone, Debug)]
pub struct SummaryRow {
    /// What is measured.
    pub measure: String,
    /// Table I's value.
    pub table1: f64,
    /// The drawn scenarios' values.
    pub values: Vec<f64>,
    /// Median.
    pub median: f64,
    /// First and third quartiles.
    pub quartiles: (f64, f64),
    /// The worst scenario's value.
    pub worst: f64,
    /// A bootstrap 95% interval of the median.
    pub interval: (f64, f64),
    /// Whether it is a ratio to rte (drawn in the figure).
    pub ratio: bool,
    /// Decimals it is shown with (a count's median may be a half).
    pub decimals: usize,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (x - lo as f64)
}

/// The median of `values` and a bootstrap 95% interval of it (percentile
/// method, [`BOOTSTRAP`] resamples, seeded).
pub fn median_interval(values: &[f64], seed: u64) -> (f64, (f64, f64)) {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let median = quantile(&sorted, 0.5);
    if sorted.len() < 2 {
        return (median, (median, median));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut medians: Vec<f64> = (0..BOOTSTRAP)
        .map(|_| {
            let mut resample: Vec<f64> = (0..sorted.len())
                .map(|_| sorted[rng.random_range(0..sorted.len())])
                .collect();
            resample.sort_by(f64::total_cmp);
            quantile(&resample, 0.5)
        })
        .collect();
    medians.sort_by(f64::total_cmp);
    (
        median,
        (quantile(&medians, 0.025), quantile(&medians, 0.975)),
    )
}

fn row(
    measure: String,
    table1: f64,
    values: Vec<f64>,
    better: Better,
    ratio: bool,
    seed: u64,
) -> SummaryRow {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let (median, interval) = median_interval(&values, seed);
    let worst = match better {
        Better::Higher => sorted.first(),
        Better::Lower => sorted.last(),
    }
    .copied()
    .unwrap_or(f64::NAN);
    SummaryRow {
        table1,
        median,
        quartiles: (quantile(&sorted, 0.25), quantile(&sorted, 0.75)),
        worst,
        interval,
        ratio,
        decimals: if measure_is_count(&measure) { 1 } else { 3 },
        values,
        measure,
    }
}

fn measure_is_count(measure: &str) -> bool {
    measure.ends_with("clusters") || measure.ends_with("misclassified")
}

/// The median over `m`'s damaged environments of `model`'s steps (or
/// collisions) over rte's.
fn damaged_ratio(m: &ScenarioMeasures, model: &str, collisions: bool) -> f64 {
    let v: Vec<f64> = m
        .maze
        .iter()
        .filter(|r| r.damaged)
        .filter_map(|r| r.ratio(model, collisions))
        .collect();
    dynamics::stats::median(&v).unwrap_or(f64::NAN)
}

/// The share of `model`'s episodes that reached the exit.
fn reached_share(m: &ScenarioMeasures, model: &str) -> f64 {
    let (reached, total) = m
        .maze
        .iter()
        .filter_map(|r| MazeRow::of(model, r))
        .fold((0, 0), |(a, b), x| (a + x.2, b + x.3));
    if total == 0 {
        f64::NAN
    } else {
        reached as f64 / total as f64
    }
}

fn lookup(list: &[(String, f64)], model: &str) -> f64 {
    list.iter().find(|x| x.0 == model).map_or(f64::NAN, |x| x.1)
}

/// Every measure's row.
pub fn summary_rows(
    table1: &ScenarioMeasures,
    drawn: &[ScenarioMeasures],
    seed: u64,
) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    let mut add = |name: String, f: &dyn Fn(&ScenarioMeasures) -> f64, better, ratio| {
        rows.push(row(
            name,
            f(table1),
            drawn.iter().map(f).collect(),
            better,
            ratio,
            seed,
        ));
    };
    for (repr, pick) in [
        (
            "xy",
            (|m: &ScenarioMeasures| m.xy) as fn(&ScenarioMeasures) -> ClusterScore,
        ),
        ("arc", |m: &ScenarioMeasures| m.arc),
    ] {
        add(
            format!("{repr} clusters"),
            &|m| pick(m).clusters as f64,
            Better::Lower,
            false,
        );
        add(
            format!("{repr} misclassified"),
            &|m| pick(m).misclassified as f64,
            Better::Lower,
            false,
        );
        add(
            format!("{repr} ARI"),
            &|m| pick(m).ari,
            Better::Higher,
            false,
        );
    }
    for model in MODELS {
        for (k, step) in ERROR_STEPS.iter().enumerate() {
            let name = model.name();
            add(
                format!("{name} error at step {step} (m^2)"),
                &|m| {
                    m.errors
                        .iter()
                        .find(|e| e.0 == name)
                        .map_or(f64::NAN, |e| e.1[k])
                },
                Better::Lower,
                false,
            );
        }
    }
    for model in [Model::DpmmXy, Model::DpmmArc] {
        let name = model.name();
        add(
            format!("{name} own-cluster weight at step {OWN_WEIGHT_STEP}"),
            &|m| lookup(&m.own_weight, name),
            Better::Higher,
            false,
        );
        add(
            format!("{name} unseen: new-situation weight at step {NEW_WEIGHT_STEP}"),
            &|m| lookup(&m.new_weight, name),
            Better::Higher,
            false,
        );
    }
    for model in [Model::DpmmXy, Model::DpmmArc] {
        let name = model.name();
        add(
            format!("{name} / rte steps (median over damaged environments)"),
            &|m| damaged_ratio(m, name, false),
            Better::Lower,
            true,
        );
        add(
            format!("{name} / rte collisions (median over damaged environments)"),
            &|m| damaged_ratio(m, name, true),
            Better::Lower,
            true,
        );
    }
    for model in MODELS {
        let name = model.name();
        add(
            format!("{name} reached the exit (share of episodes)"),
            &|m| reached_share(m, name),
            Better::Higher,
            false,
        );
    }
    rows
}

fn one_line(m: &ScenarioMeasures) -> String {
    format!(
        "xy {} clusters, misclassified {}, ARI {:.3}; arc {} clusters, misclassified {}, ARI {:.3}; dpmm-xy/rte steps {:.2}",
        m.xy.clusters,
        m.xy.misclassified,
        m.xy.ari,
        m.arc.clusters,
        m.arc.misclassified,
        m.arc.ari,
        damaged_ratio(m, "dpmm-xy", false)
    )
}

/// The command's last line.
pub fn last_line(drawn: &[ScenarioMeasures]) -> String {
    let ari: Vec<f64> = drawn.iter().map(|m| m.xy.ari).collect();
    let (median, _) = median_interval(&ari, 0);
    let worst = ari.iter().copied().fold(f64::INFINITY, f64::min);
    let good = drawn.iter().filter(|m| m.xy.misclassified <= 2).count();
    let pooled: Vec<f64> = drawn
        .iter()
        .flat_map(|m| m.maze.iter().filter(|r| r.damaged))
        .filter_map(|r| r.ratio("dpmm-xy", false))
        .collect();
    format!(
        "generalization: {} scenarios, xy ARI median {median:.3} (worst {worst:.3}), misclassified <= 2 in {good}/{}, dpmm-xy/rte steps median {:.2}",
        drawn.len(),
        drawn.len(),
        dynamics::stats::median(&pooled).unwrap_or(f64::NAN)
    )
}

fn fmt(x: f64, decimals: usize) -> String {
    if x.is_nan() {
        "-".into()
    } else {
        format!("{x:.decimals$}")
    }
}

fn markdown(
    args: &GeneralizationArgs,
    rows: &[SummaryRow],
    drawn: &[ScenarioMeasures],
    variability: Option<&Variability>,
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Generalization over {} random scenarios\n\n`colearn experiment generalization --offline {} --scenarios {} --seed {} --starts {} --repetitions {}`. Each scenario: {DRAWN_ENVIRONMENTS} environments of distinct damage states, friction and torque from U(0.7, 1), Table I's episode counts in random order, an unseen environment of another damage (`scenario-K/scenario.toml`). Table I's own row is the same pipeline on Table I. Maze ratios: each model's mean steps (collisions) over the episodes that reached the exit, over rte's, the median over a scenario's damaged environments. Interval: bootstrap 95% of the median ({BOOTSTRAP} resamples).\n",
        drawn.len(),
        args.offline.display(),
        args.scenarios,
        args.seed,
        args.starts,
        args.repetitions
    );
    let _ = writeln!(
        out,
        "| measure | Table I | median | quartiles | worst | 95% interval of the median |\n|---|---|---|---|---|---|"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} - {} | {} | {} - {} |",
            r.measure,
            fmt(r.table1, r.decimals),
            fmt(r.median, r.decimals),
            fmt(r.quartiles.0, r.decimals),
            fmt(r.quartiles.1, r.decimals),
            fmt(r.worst, r.decimals),
            fmt(r.interval.0, r.decimals),
            fmt(r.interval.1, r.decimals)
        );
    }
    let _ = writeln!(out, "\n## Per scenario\n");
    let _ = writeln!(
        out,
        "| scenario | xy clusters / misclassified / ARI | arc clusters / misclassified / ARI | dpmm-xy / rte steps | dpmm-arc / rte steps |\n|---|---|---|---|---|"
    );
    for m in drawn {
        let _ = writeln!(
            out,
            "| {} | {} / {} / {:.3} | {} / {} / {:.3} | {} | {} |",
            m.scenario,
            m.xy.clusters,
            m.xy.misclassified,
            m.xy.ari,
            m.arc.clusters,
            m.arc.misclassified,
            m.arc.ari,
            fmt(damaged_ratio(m, "dpmm-xy", false), 3),
            fmt(damaged_ratio(m, "dpmm-arc", false), 3)
        );
    }
    if let Some(v) = variability {
        let _ = writeln!(
            out,
            "\n## One scenario's variability ({})\n\n| seed | xy clusters / misclassified / ARI | arc clusters / misclassified / ARI | dpmm-xy / rte steps | dpmm-arc / rte steps |\n|---|---|---|---|---|",
            v.scenario
        );
        for (k, (seed, xy, arc)) in v.clusterings.iter().enumerate() {
            let (xs, as_) = v.maze.get(k).map_or((f64::NAN, f64::NAN), |m| (m.1, m.2));
            let _ = writeln!(
                out,
                "| {seed} | {} / {} / {:.3} | {} / {} / {:.3} | {} | {} |",
                xy.clusters,
                xy.misclassified,
                xy.ari,
                arc.clusters,
                arc.misclassified,
                arc.ari,
                fmt(xs, 3),
                fmt(as_, 3)
            );
        }
        let _ = writeln!(
            out,
            "\n(the sampler's seed for the clusterings; the maze's start seed for the ratios, over the system of the first seed)"
        );
    }
    let _ = writeln!(out, "\n{}", last_line(drawn));
    out
}

fn write_csv(path: &Path, table1: &ScenarioMeasures, drawn: &[ScenarioMeasures]) -> Result<()> {
    let mut text = String::from(
        "scenario,xy_clusters,xy_misclassified,xy_ari,arc_clusters,arc_misclassified,arc_ari,dpmm_xy_own_weight,dpmm_xy_new_weight,dpmm_xy_rte_steps,dpmm_arc_rte_steps,dpmm_xy_rte_collisions,dpmm_arc_rte_collisions\n",
    );
    for m in std::iter::once(table1).chain(drawn) {
        let _ = writeln!(
            text,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            m.scenario,
            m.xy.clusters,
            m.xy.misclassified,
            m.xy.ari,
            m.arc.clusters,
            m.arc.misclassified,
            m.arc.ari,
            lookup(&m.own_weight, "dpmm-xy"),
            lookup(&m.new_weight, "dpmm-xy"),
            damaged_ratio(m, "dpmm-xy", false),
            damaged_ratio(m, "dpmm-arc", false),
            damaged_ratio(m, "dpmm-xy", true),
            damaged_ratio(m, "dpmm-arc", true)
        );
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The headline ratios' distributions: one column per ratio, a dot per
/// scenario, the median as a bar, Table I's value as a cross.
fn plot(rows: &[SummaryRow], out: &Path) -> Result<()> {
    figure::init();
    let shown: Vec<&SummaryRow> = rows.iter().filter(|r| r.ratio).collect();
    let top = shown
        .iter()
        .flat_map(|r| r.values.iter().chain([&r.table1]))
        .copied()
        .filter(|v| v.is_finite())
        .fold(1.2_f64, f64::max)
        * 1.05;
    let root = BitMapBackend::new(out, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let labels: Vec<String> = shown
        .iter()
        .map(|r| r.measure.split(" (").next().unwrap_or("").to_owned())
        .collect();
    let formatter = |x: &f64| {
        let k = x.round();
        if (x - k).abs() < 1e-6 && k >= 0.0 {
            labels.get(k as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let mut chart = figure::Frame {
        caption: "Ratios to rte over random scenarios (median over damaged environments; x Table I)",
        y_desc: "ratio to rte",
        x_labels: Some(shown.len() * 2 + 1),
        x_label_formatter: Some(&formatter),
        ..figure::Frame::default()
    }
    .chart(&root, -0.5..shown.len() as f64 - 0.5, 0.0..top)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            [(-0.5, 1.0), (shown.len() as f64 - 0.5, 1.0)],
            BLACK.mix(0.4).stroke_width(1),
        )))
        .drawn()?;
    for (k, r) in shown.iter().enumerate() {
        let colour = figure::series_color(k);
        let x = k as f64;
        let n = r.values.len().max(1) as f64;
        chart
            .draw_series(
                r.values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(i, &v)| {
                        // Spread the dots sideways so that equal values show.
                        let dx = (i as f64 / n - 0.5) * 0.3;
                        Circle::new((x + dx, v), 4, colour.filled())
                    }),
            )
            .drawn()?;
        if r.median.is_finite() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    [(x - 0.25, r.median), (x + 0.25, r.median)],
                    colour.stroke_width(3),
                )))
                .drawn()?;
        }
        if r.table1.is_finite() {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (x + 0.3, r.table1),
                    7,
                    BLACK.stroke_width(2),
                )))
                .drawn()?;
        }
    }
    root.present().drawn()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_interval_holds_the_median_and_is_seeded() {
        let v: Vec<f64> = (0..21).map(f64::from).collect();
        let (m, (lo, hi)) = median_interval(&v, 3);
        assert_eq!(m, 10.0);
        assert!(lo <= m && m <= hi && lo >= 0.0 && hi <= 20.0, "{lo} {hi}");
        assert!(hi - lo < 10.0);
        assert_eq!(median_interval(&v, 3), median_interval(&v, 3));
        // A constant sample: a point interval; NaN is left out.
        assert_eq!(median_interval(&[2.0, 2.0, f64::NAN], 1), (2.0, (2.0, 2.0)));
    }

    fn measures(name: &str, ari: f64, ratio: f64) -> ScenarioMeasures {
        ScenarioMeasures {
            scenario: name.into(),
            episodes: 50,
            xy: ClusterScore {
                clusters: 4,
                misclassified: if ari > 0.9 { 1 } else { 5 },
                ari,
            },
            arc: ClusterScore {
                clusters: 5,
                misclassified: 3,
                ari: 0.8,
            },
            errors: Vec::new(),
            own_weight: vec![("dpmm-xy".into(), 0.9)],
            new_weight: vec![("dpmm-xy".into(), 0.7)],
            maze: vec![
                MazeRow {
                    environment: "env 1".into(),
                    damaged: false,
                    models: vec![
                        ("dpmm-xy".into(), 100.0, 1.0, 10, 10),
                        ("rte".into(), 10.0, 1.0, 10, 10),
                    ],
                },
                MazeRow {
                    environment: "env 2".into(),
                    damaged: true,
                    models: vec![
                        ("dpmm-xy".into(), 10.0 * ratio, 2.0, 9, 10),
                        ("rte".into(), 10.0, 4.0, 8, 10),
                    ],
                },
            ],
        }
    }

    #[test]
    fn ratios_are_over_the_damaged_environments_and_the_worst_is_the_bad_end() {
        let drawn = [
            measures("a", 0.95, 0.5),
            measures("b", 0.6, 0.9),
            measures("c", 1.0, 0.7),
        ];
        let rows = summary_rows(&measures("t", 1.0, 0.6), &drawn, 1);
        let steps = rows
            .iter()
            .find(|r| r.measure.starts_with("dpmm-xy / rte steps"))
            .unwrap();
        // The intact environment's 10x is left out.
        assert_eq!(steps.values, [0.5, 0.9, 0.7]);
        assert!((steps.median - 0.7).abs() < 1e-12);
        assert!((steps.worst - 0.9).abs() < 1e-12);
        assert!((steps.table1 - 0.6).abs() < 1e-12);
        let ari = rows.iter().find(|r| r.measure == "xy ARI").unwrap();
        assert_eq!(ari.worst, 0.6);
        let reached = rows
            .iter()
            .find(|r| r.measure.starts_with("dpmm-xy reached"))
            .unwrap();
        assert!((reached.median - 19.0 / 20.0).abs() < 1e-12);
        assert_eq!(
            last_line(&drawn),
            "generalization: 3 scenarios, xy ARI median 0.950 (worst 0.600), misclassified <= 2 in 2/3, dpmm-xy/rte steps median 0.70"
        );
    }
}
