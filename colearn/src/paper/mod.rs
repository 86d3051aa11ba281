//! `colearn paper`: every figure (Fig. 7-19) and table (I, II) of the paper
//! from one command. It chains the stages the other commands run one by one
//! (MAP-Elites, the offline chain, Table I's archive, the two clusterings,
//! the dynamics experiment, Table II) into one folder, then writes its
//! `index.md` ([`index`]) with the paper's numbers beside ours.
//!
//! Resumable (`progress::stages`): the offline chain's stages are skipped
//! when their artifacts record the inputs they would be made from now; the
//! others leave a marker in `OUT/stages/` holding what they were run with,
//! and a rerun skips one whose marker matches and whose outputs exist,
//! unless an earlier stage ran. Every stage's marker keeps how long it
//! took. MAP-Elites and the distortion stage also resume inside a stage
//! (their own checkpoints). This module owns only the order: every stage is
//! another module's function.

mod index;
mod preset;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use dynamics::Representation;
use learner_proc::Model;

use experiments::adaptation_cli::DynamicsArgs;
use experiments::table2::{PlannerKind, Table2Args};
pub use preset::{PaperPaths, PaperPreset};
use preset::{copy, figure_name};
use progress::{Stages, human};
/// The options of `colearn paper`.
#[derive(clap::Args, Debug)]
pub struct PaperArgs {
    /// The sizes of the run.
    #[arg(long, value_enum, default_value = "quick")]
    pub preset: PaperPreset,
    /// The folder of index.md, figures/ and every artifact (default:
    /// out/paper-PRESET).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Copy index.md and figures/ here as well (e.g. docs/paper).
    #[arg(long, value_name = "DIR")]
    pub publish: Option<PathBuf>,
    /// Use this repertoire instead of building one by MAP-Elites (e.g. a
    /// paper-preset run made earlier with `colearn map-elites`).
    #[arg(long, value_name = "FILE.rep")]
    pub repertoire: Option<PathBuf>,
    /// Seed of every stage.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads (default: all cores); no result depends on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Repetitions of the dynamics experiment (Fig. 14-17; Sec. VI-B: 100).
    #[arg(long, default_value_t = experiments::adaptation::REPETITIONS)]
    pub repetitions: usize,
    /// Random starts per environment of Table II (Sec. VI-C: 100).
    #[arg(long, default_value_t = experiments::table2::STARTS)]
    pub starts: usize,
    /// The environments of the archive, the experiments and Table II (a
    /// scenario file, `colearn scenario`; default Table I's). The paper's
    /// numbers are quoted beside Table I's only.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
}

impl PaperArgs {
    /// The run's folder: `--out`, or `out/paper-PRESET`.
    pub fn dir(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/paper-{}", self.preset.name())))
    }
}

const MODELS: [Model; 4] = [Model::DpmmXy, Model::DpmmArc, Model::Rte, Model::None];
const REPRESENTATIONS: [Representation; 2] = [Representation::Displacement, Representation::Arc];

/// How many stages [`artifact_stages`] takes.
pub const ARTIFACT_STAGES: usize = 2 + offline::chain::STAGES;

/// The stages that build the artifacts every experiment reads, in
/// `paths`: the repertoire (MAP-Elites, unless `given_repertoire`; Fig. 7),
/// the offline chain (Fig. 8-11) and Table I's archive. `colearn paper`
/// and `colearn demo` both start with them.
pub fn artifact_stages(
    stages: &mut Stages,
    paths: &PaperPaths,
    preset: PaperPreset,
    given_repertoire: bool,
    scenario: &dynamics::Scenario,
    seed: u64,
    threads: usize,
) -> Result<()> {
    std::fs::create_dir_all(&paths.figures)
        .with_context(|| format!("creating {}", paths.figures.display()))?;
    let label = stages.label();
    let repertoire_key = if given_repertoire {
        format!("given {}", paths.repertoire.display())
    } else {
        // The physics in the key: a repertoire simulated on other physics
        // is not current.
        format!(
            "map-elites {} seed {seed} physics {:#018x}",
            preset.name(),
            robot::PHYSICS_FINGERPRINT
        )
    };
    // Run for a missing figure only, the stage keeps the repertoire it made;
    // run for another key (preset, seed, physics), it makes a new one.
    let repertoire_current = stages.completed_with("repertoire", &repertoire_key);
    stages.run(
        "repertoire",
        &repertoire_key,
        &[&paths.repertoire, &paths.figure(7)],
        || {
            if !given_repertoire {
                crate::artifacts::build_repertoire(
                    &paths.repertoire,
                    preset.map_elites(),
                    seed,
                    label,
                    repertoire_current,
                )?;
            }
            // Fig. 7 is MAP-Elites' outcome: the baselines come later.
            let repertoire = dynamics::Repertoire::load_unmeasured(&paths.repertoire)?;
            map_elites::repertoire_plot::plot_repertoire(
                &repertoire,
                &format!(
                    "The repertoire (Fig. 7): {} gaits in {} of {} cells",
                    repertoire.len(),
                    repertoire.filled_cells(),
                    repertoire.grid().cell_count()
                ),
                &paths.figure(7),
            )
        },
    )?;

    // The offline chain's stages are content-checked: each is skipped when
    // its artifact records the inputs it would be made from now.
    let settings = offline::OfflineSettings::preset(preset.offline(), seed, threads);
    let summary = offline::chain::run(stages, &paths.repertoire, &paths.offline, &settings)?;
    paths.take_figures(
        &dynamics::OfflinePaths::in_dir(&paths.offline).figures,
        8..=11,
    )?;
    let (xy, arc) = offline::chain::heldout_ratios(&summary.heldout);
    let offline_summary = paths.offline.join("summary.txt");
    std::fs::write(
        &offline_summary,
        format!("{summary}\nheld-out median RMSE over the baseline's: xy {xy:.3}, arc {arc:.3}\n"),
    )
    .with_context(|| format!("writing {}", offline_summary.display()))?;

    let table1_summary = paths.dir.join("table1.txt");
    // The key holds the whole scenario: another file of the same name is
    // another archive.
    stages.run(
        "table1",
        &format!(
            "seed {seed} scenario {}",
            scenario.to_toml().replace('\n', " ")
        ),
        &[&paths.archive, &table1_summary],
        || {
            for suffix in ["", "-wal", "-shm"] {
                let _ = std::fs::remove_file(format!("{}{suffix}", paths.archive.display()));
            }
            let line = experiments::labelled_archive::build(
                &paths.offline,
                &paths.archive,
                scenario,
                seed,
                threads,
            )?;
            println!("{line}");
            std::fs::write(&table1_summary, format!("{line}\n"))?;
            Ok(())
        },
    )?;
    Ok(())
}

/// Runs `colearn paper`.
pub fn run(args: &PaperArgs) -> Result<()> {
    let started = Instant::now();
    let dir = args.dir();
    let paths = PaperPaths::in_dir(&dir, args.repertoire.as_deref());
    let threads = args.threads.unwrap_or_else(parallel::default_threads);
    let seed = args.seed;
    let preset = args.preset;
    // The artifacts, the two clusterings, the dynamics experiment, Table II
    // and the index.
    let scenario = dynamics::Scenario::load_or_table1(args.scenario.as_deref())?;
    let mut stages = Stages::new(&dir, "paper", ARTIFACT_STAGES + 4)?;

    artifact_stages(
        &mut stages,
        &paths,
        preset,
        args.repertoire.is_some(),
        &scenario,
        seed,
        threads,
    )?;

    let systems: Vec<PathBuf> = REPRESENTATIONS.iter().map(|&r| paths.system(r)).collect();
    let system_refs: Vec<&Path> = systems.iter().map(PathBuf::as_path).collect();
    stages.run(
        "cluster",
        &format!("seed {seed} sweeps {}", dpmm::gibbs::SWEEPS),
        &system_refs,
        || {
            for &representation in &REPRESENTATIONS {
                let options =
                    archive_proc::cluster::ClusterOptions::fresh(representation, seed, threads);
                let clustering = archive_proc::cluster_report::cluster_archive(
                    &paths.archive,
                    &paths.offline,
                    &options,
                    &paths.system(representation),
                    &paths.report(representation),
                )?;
                println!("{}", clustering.last_line());
            }
            archive_proc::cluster_report::fig13_of(
                &paths.archive,
                &paths.offline,
                &systems,
                &paths.figure(13),
            )
        },
    )?;

    stages.run(
        "dynamics",
        &format!("seed {seed} repetitions {}", args.repetitions),
        &[&paths.dynamics.join("summary.txt")],
        || {
            let outcome = experiments::adaptation_cli::run_in(
                &DynamicsArgs {
                    offline: paths.offline.clone(),
                    systems: systems.clone(),
                    archive: Some(paths.archive.clone()),
                    models: MODELS.to_vec(),
                    repetitions: args.repetitions,
                    steps: experiments::adaptation::STEPS,
                    seed,
                    threads: Some(threads),
                    out: paths.dynamics.clone(),
                    scenario: None,
                },
                &scenario,
            )?;
            print!("{}", outcome.summary);
            paths.take_figures(&paths.dynamics, 14..=17)
        },
    )?;

    stages.run(
        "table2",
        &format!("seed {seed} starts {}", args.starts),
        &[&paths.table2.join("table2.md")],
        || {
            let (text, _) = experiments::table2::run_in(
                &Table2Args {
                    offline: paths.offline.clone(),
                    systems: systems.clone(),
                    models: MODELS.to_vec(),
                    environments: Vec::new(),
                    starts: args.starts,
                    max_steps: experiments::episode::DEFAULT_MAX_STEPS,
                    seed,
                    threads: Some(threads),
                    out: paths.table2.clone(),
                    rte_length_scale: learner_proc::RteConfig::default().length_scale,
                    rte_noise: learner_proc::RteConfig::default().noise_variance,
                    planner: vec![PlannerKind::Colearn],
                    live: false,
                    scenario: None,
                    calibrate_variances: false,
                },
                &scenario,
            )?;
            println!("{text}");
            paths.take_figures(&paths.table2, 18..=19)
        },
    )?;

    // Fig. 12 and the index depend on no artifact: they are always redrawn.
    experiments::figures::plot_first_episodes(
        &maze::Maze::paper(),
        &[],
        "The maze (Fig. 12): walls, exit (green), start area (blue), suggested path (grey)",
        &paths.figure(12),
    )?;
    let index = dir.join("index.md");
    let tag = stages.begin("index");
    let text = index::write(
        &paths,
        preset,
        args.repertoire.is_some(),
        seed,
        &stages.times,
        started.elapsed(),
        &scenario,
    )?;
    std::fs::write(&index, text).with_context(|| format!("writing {}", index.display()))?;
    progress::line(&format!("{tag}: {}", index.display()));
    if let Some(publish) = &args.publish {
        publish_to(&paths, publish)?;
        progress::line(&format!(
            "paper: published index.md and figures/ to {}",
            publish.display()
        ));
    }
    println!(
        "paper: {} preset in {} ({} of stage time) -> {}",
        preset.name(),
        human(started.elapsed().as_secs_f64()),
        human(progress::total_seconds(&stages.times)),
        index.display()
    );
    Ok(())
}

/// Copies the index and every figure into `to` (`to/index.md`,
/// `to/figures/`).
fn publish_to(paths: &PaperPaths, to: &Path) -> Result<()> {
    let figures = to.join("figures");
    std::fs::create_dir_all(&figures).with_context(|| format!("creating {}", figures.display()))?;
    copy(&paths.dir.join("index.md"), &to.join("index.md"))?;
    for n in 7..=19 {
        let from = paths.figure(n);
        if from.exists() {
            copy(&from, &figures.join(figure_name(n)))?;
        }
    }
    Ok(())
}
