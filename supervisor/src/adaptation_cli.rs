//! `colearn experiment dynamics`: the adaptation experiment (Fig. 14-16)
//! and, given the archive the system was clustered from, Fig. 17's
//! incremental update.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use archive_proc::Archive;
use archive_proc::cluster::{ClusterOptions, OfflineInputs};
use dpmm::gibbs::GibbsConfig;
use dynamics::{AdaptationSystem, Representation};
use learner_proc::{MixtureContext, MixtureInputs, Model};
use offline::table1::{TABLE_I, TableIEnvironment, UNSEEN};

use crate::adaptation::{self, AdaptationExperiment, AdaptationResults, NamedEnvironment};
use crate::adaptation_figures::{plot_errors, plot_weights, write_csv};

pub use dpmm::gibbs::UPDATE_SWEEPS;
/// The clusters drawn by name in Fig. 15 (the rest are summed).
const SHOWN_CLUSTERS: usize = 4;

/// The options of `colearn experiment dynamics`.
#[derive(clap::Args, Debug)]
pub struct DynamicsArgs {
    /// The offline directory (kept repertoire, basis, priors).
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// An adaptation system (from `archive-proc cluster`): one of each
    /// representation the models need, given as `--system XY.sys --system
    /// ARC.sys` (dpmm-xy uses the xy one, dpmm-arc the arc one).
    #[arg(long = "system", value_name = "SYSTEM", required = true)]
    pub systems: Vec<PathBuf>,
    /// The archive the systems were clustered from (`colearn table1`): with
    /// it, Fig. 17 (one 35-interaction episode of the unseen environment
    /// added to a copy, 20 more sweeps from each system, Fig. 16 again) and
    /// the weight of each environment's own cluster.
    #[arg(long, value_name = "DB")]
    pub archive: Option<PathBuf>,
    /// Models compared, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "dpmm-xy,dpmm-arc,rte,none"
    )]
    pub models: Vec<Model>,
    /// Repetitions per environment (Sec. VI-B: 100).
    #[arg(long, default_value_t = adaptation::REPETITIONS)]
    pub repetitions: usize,
    /// Interactions per repetition (Sec. VI-B: 20).
    #[arg(long, default_value_t = adaptation::STEPS)]
    pub steps: usize,
    /// Seed of the actual outcomes, the gaits drawn and their executions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads (default: all cores); the results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory of the CSV files and fig14.png ... fig17.png.
    #[arg(long, default_value = "out/dynamics")]
    pub out: PathBuf,
}

fn named(e: &TableIEnvironment) -> NamedEnvironment {
    NamedEnvironment {
        name: e.name.to_string(),
        key: u64::from(e.robot),
        label: e.nominal,
    }
}

/// The systems of `paths`, at most one per representation, and one for
/// every mixture model of `models`.
fn load_systems(paths: &[PathBuf], models: &[Model]) -> Result<Vec<AdaptationSystem>> {
    let mut systems: Vec<AdaptationSystem> = Vec::new();
    for path in paths {
        let system: AdaptationSystem = dynamics::artifact::load(path)
            .with_context(|| format!("reading the adaptation system {}", path.display()))?;
        anyhow::ensure!(
            systems
                .iter()
                .all(|s| s.representation != system.representation),
            "{}: a second {:?} adaptation system (give one per representation)",
            path.display(),
            system.representation
        );
        systems.push(system);
    }
    for &model in models {
        let Some(representation) = model.representation() else {
            continue;
        };
        let name = archive_proc::cluster_report::short_name(representation);
        anyhow::ensure!(
            systems.iter().any(|s| s.representation == representation),
            "{} needs an {name} adaptation system: add --system FILE (archive-proc cluster --representation {name}) or leave it out of --models",
            model.name()
        );
    }
    Ok(systems)
}

/// The mixture inputs of every system.
fn mixtures(inputs: &OfflineInputs, systems: &[AdaptationSystem]) -> Result<Vec<MixtureInputs>> {
    let context = MixtureContext::new(inputs.basis.clone(), &inputs.priors, &inputs.kept)?;
    Ok(systems
        .iter()
        .map(|system| MixtureInputs {
            system: system.clone(),
            context: context.clone(),
        })
        .collect())
}

/// The mixture inputs of the systems at `paths` (in their order) over the
/// offline directory `dir`, checked to cover every mixture model of
/// `models`.
pub fn mixtures_of(dir: &Path, paths: &[PathBuf], models: &[Model]) -> Result<Vec<MixtureInputs>> {
    let systems = load_systems(paths, models)?;
    if systems.is_empty() {
        return Ok(Vec::new());
    }
    let context = MixtureContext::load(dir)?;
    Ok(systems
        .into_iter()
        .map(|system| MixtureInputs {
            system,
            context: context.clone(),
        })
        .collect())
}

/// The model that uses `system`.
fn model_of(system: &AdaptationSystem) -> Model {
    [Model::DpmmXy, Model::DpmmArc]
        .into_iter()
        .find(|m| m.representation() == Some(system.representation))
        .unwrap_or(Model::DpmmXy)
}

/// Runs `colearn experiment dynamics`.
pub fn run(args: &DynamicsArgs) -> Result<()> {
    let inputs = OfflineInputs::load(&args.offline)?;
    let systems = load_systems(&args.systems, &args.models)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut environments: Vec<NamedEnvironment> = TABLE_I.iter().map(named).collect();
    environments.push(named(&UNSEEN));
    let experiment = AdaptationExperiment {
        environments,
        models: args.models.clone(),
        repetitions: args.repetitions,
        steps: args.steps,
        seed: args.seed,
        threads,
    };
    std::fs::create_dir_all(&args.out)?;
    let results = measure(&experiment, &inputs, &systems, "adaptation")?;
    write_csv(&results, &args.out)?;
    let fig = |n: u32| args.out.join(format!("fig{n}.png"));
    let table_i: Vec<&str> = TABLE_I.iter().map(|e| e.name).collect();
    plot_errors(
        &results,
        &table_i,
        "Prediction error against steps in Table I's environments (Fig. 14)",
        &fig(14),
    )?;
    plot_weights(&results, &["env 3", UNSEEN.name], SHOWN_CLUSTERS, &fig(15))?;
    plot_errors(
        &results,
        &[UNSEEN.name],
        "Prediction error in the unseen environment (Fig. 16)",
        &fig(16),
    )?;
    // What the run found, printed and kept as summary.txt (`colearn paper`
    // quotes it).
    let mut summary = String::new();
    write_errors(&mut summary, &results);
    if let Some(db) = &args.archive {
        for system in &systems {
            write_own_cluster_weights(&mut summary, &results, system);
        }
        let update_dir = args.out.join("fig17");
        let updated = systems
            .iter()
            .map(|s| {
                update(
                    db,
                    &inputs,
                    s,
                    args.seed,
                    threads,
                    &update_dir,
                    &mut summary,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let after = AdaptationExperiment {
            environments: vec![named(&UNSEEN)],
            ..experiment
        };
        let results = measure(&after, &inputs, &updated, "after the update")?;
        write_csv(&results, &update_dir)?;
        plot_errors(
            &results,
            &[UNSEEN.name],
            "Prediction error in the unseen environment after its episode is clustered (Fig. 17)",
            &fig(17),
        )?;
        summary.push_str("after the update:\n");
        write_errors(&mut summary, &results);
        for system in &updated {
            let model = model_of(system).name();
            let Some(w) = results.weights.iter().find(|w| w.model == model) else {
                continue;
            };
            let mean = w.mean();
            if let (Some(step), Some(c)) = (mean.get(5), cluster_of_robot(system, UNSEEN.robot)) {
                summary.push_str(&format!(
                    "  {model} (system v{}): weight of the cluster holding the unseen episode at step 5: {:.3}\n",
                    system.version, step[c]
                ));
            }
        }
    }
    print!("{summary}");
    let summary_path = args.out.join("summary.txt");
    std::fs::write(&summary_path, &summary)
        .with_context(|| format!("writing {}", summary_path.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The experiment over `systems`, with a progress bar.
fn measure(
    experiment: &AdaptationExperiment,
    inputs: &OfflineInputs,
    systems: &[AdaptationSystem],
    what: &str,
) -> Result<AdaptationResults> {
    let mixtures = mixtures(inputs, systems)?;
    let total = experiment.environments.len() * experiment.repetitions;
    let bar = offline::chain::bar(what, total as u64);
    let results = adaptation::run(experiment, &inputs.kept, &mixtures, &|done, _| {
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    Ok(results)
}

/// One line per environment and model: the mean error at a few steps.
fn write_errors(out: &mut String, results: &AdaptationResults) {
    for c in &results.curves {
        let s = c.summary();
        let at = |t: usize| s.get(t).map_or(f64::NAN, |v| v.0);
        out.push_str(&format!(
            "  {:8} {:8} error (m^2) at step 0 {:.3}, 1 {:.3}, 5 {:.3}, 10 {:.3}, {} {:.3}\n",
            c.environment,
            c.model,
            at(0),
            at(1),
            at(5),
            at(10),
            s.len().saturating_sub(1),
            at(s.len().saturating_sub(1))
        ));
    }
}

/// The cluster holding most of robot `robot`'s episodes (Table I's robot
/// ids name the environments).
fn cluster_of_robot(system: &AdaptationSystem, robot: u32) -> Option<usize> {
    let mut count: HashMap<u32, usize> = HashMap::new();
    for (id, c) in &system.assignment {
        if id.robot() == robot && *c != u32::MAX {
            *count.entry(*c).or_default() += 1;
        }
    }
    count
        .into_iter()
        .max_by_key(|&(c, n)| (n, std::cmp::Reverse(c)))
        .map(|(c, _)| c as usize)
}

/// The mean weight, at step 5, of each Table I environment's own cluster
/// (the one holding most of its episodes in `system`, found by their robot
/// ids: `colearn table1` gives each environment its own), in the mixture of
/// `system`'s model.
fn write_own_cluster_weights(
    out: &mut String,
    results: &AdaptationResults,
    system: &AdaptationSystem,
) {
    let model = model_of(system).name();
    for e in &TABLE_I {
        let Some(c) = cluster_of_robot(system, e.robot) else {
            continue;
        };
        if let Some(step) = results
            .weights
            .iter()
            .find(|w| w.environment == e.name && w.model == model)
            .and_then(|w| w.mean().get(5).cloned())
        {
            out.push_str(&format!(
                "  {:8} {model} weight of its cluster ({c}) at step 5: {:.3}\n",
                e.name, step[c]
            ));
        }
    }
}

/// Stores generated episodes through the robots' store, each with its true
/// environment as its label (for evaluation only); returns how many were
/// new.
pub fn store_labelled(
    archive: &mut Archive,
    episodes: &[offline::table1::LabelledEpisode],
) -> Result<usize> {
    let mut stored = 0;
    for e in episodes {
        if archive.store(&e.episode)? == archive_proc::StoreOutcome::Stored {
            stored += 1;
        }
        archive.set_label(e.episode.id, e.label, &e.environment)?;
    }
    Ok(stored)
}

/// Fig. 17's update: a copy of the archive in `dir` with one episode of the
/// unseen environment added, clustered by [`UPDATE_SWEEPS`] sweeps from
/// `system`; the new system is saved as `dir/system-xy.sys` or
/// `dir/system-arc.sys`.
fn update(
    db: &Path,
    inputs: &OfflineInputs,
    system: &AdaptationSystem,
    seed: u64,
    threads: usize,
    dir: &Path,
    summary: &mut String,
) -> Result<AdaptationSystem> {
    std::fs::create_dir_all(dir)?;
    let copy = dir.join("archive.db");
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", copy.display()));
    }
    let source = Archive::open_existing(db)?;
    let mut archive = Archive::open(&copy)?;
    let kept_id = dynamics::RepertoireId::of(&inputs.kept);
    archive.bind_repertoire(kept_id, inputs.kept.len() as u32)?;
    let labels = source.labels()?;
    for e in source.episodes()? {
        archive.store(&e)?;
        if let Some((name, label)) = labels.get(&e.id) {
            archive.set_label(e.id, name, label)?;
        }
    }
    let added = offline::table1::generate(&inputs.kept, &[UNSEEN], seed, threads, &|_| {})?;
    store_labelled(&mut archive, &added)?;
    let options = ClusterOptions {
        representation: system.representation,
        gibbs: GibbsConfig {
            sweeps: UPDATE_SWEEPS,
            seed,
            alpha: system.alpha,
            large_threshold: system.large_threshold as usize,
        },
        threads,
        export_likelihoods: None,
        from: Some(system.clone()),
        cancel: None,
    };
    let outcome = archive_proc::cluster::cluster(&archive, inputs, &options)?;
    let path = dir.join(match system.representation {
        Representation::Displacement => "system-xy.sys",
        Representation::Arc => "system-arc.sys",
    });
    dynamics::artifact::save(&outcome.system, &path)?;
    summary.push_str(&format!(
        "fig17: added {} unseen episode(s) of {} interactions, {} sweeps from v{}: v{} with {} clusters -> {}\n",
        added.len(),
        UNSEEN.length.unwrap_or(0),
        UPDATE_SWEEPS,
        system.version,
        outcome.system.version,
        outcome.system.clusters.len(),
        path.display()
    ));
    Ok(outcome.system)
}
