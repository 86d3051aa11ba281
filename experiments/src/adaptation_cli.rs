//! `colearn experiment dynamics`: the adaptation experiment (Fig. 14-16)
//! and, given the archive the system was clustered from, Fig. 17's
//! incremental update.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use archive_proc::Archive;
use archive_proc::cluster::{ClusterOptions, OfflineInputs};
use dpmm::gibbs::GibbsConfig;
use dynamics::table1::ScenarioEnvironment;
use dynamics::{AdaptationSystem, Representation, Scenario};
use learner_proc::{MixtureContext, MixtureInputs, Model};

use crate::adaptation::{
    self, AdaptationExperiment, AdaptationResults, NamedEnvironment, WeightTraces,
};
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
    /// The environments (a scenario file, `colearn scenario`; default
    /// Table I's with Sec. VI-B's unseen one). The systems and the archive
    /// should be of the same scenario.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
}

/// What the dynamics experiment measured.
#[derive(Debug)]
pub struct DynamicsOutcome {
    /// Every environment of the scenario and its unseen one.
    pub results: AdaptationResults,
    /// The systems the mixtures used.
    pub systems: Vec<AdaptationSystem>,
    /// The summary printed and written to `summary.txt`.
    pub summary: String,
}

fn named(e: &ScenarioEnvironment) -> NamedEnvironment {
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
        let name = representation.short_name();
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
    Model::mixture_of(system.representation)
}

/// Runs `colearn experiment dynamics`.
pub fn run(args: &DynamicsArgs) -> Result<()> {
    let scenario = Scenario::load_or_table1(args.scenario.as_deref())?;
    let outcome = run_in(args, &scenario)?;
    print!("{}", outcome.summary);
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The environment Fig. 15 draws beside the unseen one: the one with the
/// fewest episodes (Table I's env 3, the paper's choice).
fn fig15_environment(scenario: &Scenario) -> Option<&ScenarioEnvironment> {
    scenario.environments.iter().min_by_key(|e| e.episodes)
}

/// The dynamics experiment in `scenario`'s environments (and its unseen
/// one, if any), its files in `args.out`; `args.scenario` is not read.
pub fn run_in(args: &DynamicsArgs, scenario: &Scenario) -> Result<DynamicsOutcome> {
    let inputs = OfflineInputs::load(&args.offline)?;
    let systems = load_systems(&args.systems, &args.models)?;
    let threads = args.threads.unwrap_or_else(parallel::default_threads);
    let mut environments: Vec<NamedEnvironment> = scenario.environments.iter().map(named).collect();
    environments.extend(scenario.unseen.iter().map(named));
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
    let names: Vec<&str> = scenario
        .environments
        .iter()
        .map(|e| e.name.as_ref())
        .collect();
    plot_errors(
        &results,
        &names,
        &format!(
            "Prediction error against steps in {}'s environments (Fig. 14)",
            title_of(scenario)
        ),
        &fig(14),
    )?;
    let unseen = scenario.unseen.as_ref();
    let shown: Vec<&str> = fig15_environment(scenario)
        .into_iter()
        .chain(unseen)
        .map(|e| e.name.as_ref())
        .collect();
    plot_weights(&results, &shown, SHOWN_CLUSTERS, &fig(15))?;
    if let Some(u) = unseen {
        plot_errors(
            &results,
            &[u.name.as_ref()],
            "Prediction error in the unseen environment (Fig. 16)",
            &fig(16),
        )?;
    }
    // What the run found, printed and kept as summary.txt (`colearn paper`
    // quotes it).
    let mut summary = String::new();
    write_errors(&mut summary, &results);
    for system in &systems {
        write_own_cluster_weights(&mut summary, &results, system, scenario);
    }
    if let (Some(db), Some(u)) = (&args.archive, unseen) {
        let update_dir = args.out.join("fig17");
        let updated = systems
            .iter()
            .map(|s| {
                update(
                    db,
                    &inputs,
                    s,
                    u,
                    args.seed,
                    threads,
                    &update_dir,
                    &mut summary,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let after = AdaptationExperiment {
            environments: vec![named(u)],
            ..experiment
        };
        let after_results = measure(&after, &inputs, &updated, "after the update")?;
        write_csv(&after_results, &update_dir)?;
        plot_errors(
            &after_results,
            &[u.name.as_ref()],
            "Prediction error in the unseen environment after its episode is clustered (Fig. 17)",
            &fig(17),
        )?;
        summary.push_str("after the update:\n");
        write_errors(&mut summary, &after_results);
        for system in &updated {
            let model = model_of(system).name();
            let trace = after_results.weights_of(&u.name, model);
            let own = clusters_of_robot(system, u.robot);
            if let (Some(trace), false) = (trace, own.is_empty()) {
                write_weight_of(
                    &mut summary,
                    trace,
                    &own,
                    &format!(
                        "the cluster holding the unseen episode {own:?} (v{})",
                        system.version
                    ),
                );
            }
        }
    }
    let summary_path = args.out.join("summary.txt");
    std::fs::write(&summary_path, &summary)
        .with_context(|| format!("writing {}", summary_path.display()))?;
    Ok(DynamicsOutcome {
        results,
        systems,
        summary,
    })
}

/// "Table I", or the scenario's name.
pub fn title_of(scenario: &Scenario) -> String {
    if scenario.name == "table1" {
        "Table I".to_owned()
    } else {
        format!("scenario {}", scenario.name)
    }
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
    bar.finish();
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

/// The clusters in which robot `robot`'s episodes are the majority
/// (Table I's robot ids name the environments): an environment split over
/// several clusters owns them all, as the paper's env 3 owns its two ("they
/// collectively contribute to most of the posterior weights", Sec. VI-B).
pub fn clusters_of_robot(system: &AdaptationSystem, robot: u32) -> Vec<usize> {
    let mut count: HashMap<u32, HashMap<u32, usize>> = HashMap::new();
    for (id, c) in &system.assignment {
        if *c != u32::MAX {
            *count.entry(*c).or_default().entry(id.robot()).or_default() += 1;
        }
    }
    let mut owned: Vec<usize> = count
        .into_iter()
        .filter(|(_, by_robot)| {
            let mine = by_robot.get(&robot).copied().unwrap_or(0);
            mine > 0 && by_robot.iter().all(|(&r, &n)| r == robot || n < mine)
        })
        .map(|(c, _)| c as usize)
        .collect();
    owned.sort_unstable();
    owned
}

/// The steps the weight summaries quote.
const WEIGHT_STEPS: [usize; 3] = [5, 10, 20];
/// The weight the goal asks of an environment's own clusters by
/// step 5.
const OWN_WEIGHT_GOAL: f64 = 0.9;

/// One line: the mean weight of `components` (summed) in `trace` at
/// [`WEIGHT_STEPS`], and the first step from which it stays above
/// [`OWN_WEIGHT_GOAL`].
fn write_weight_of(out: &mut String, trace: &WeightTraces, components: &[usize], what: &str) {
    let mean: Vec<f64> = trace
        .mean()
        .iter()
        .map(|step| components.iter().filter_map(|&c| step.get(c)).sum())
        .collect();
    let at: Vec<String> = WEIGHT_STEPS
        .iter()
        .filter_map(|&t| mean.get(t).map(|w| format!("{t} {w:.3}")))
        .collect();
    let above = (0..mean.len())
        .find(|&t| mean[t..].iter().all(|&w| w > OWN_WEIGHT_GOAL))
        .map_or_else(
            || format!("never above {OWN_WEIGHT_GOAL}"),
            |t| format!("above {OWN_WEIGHT_GOAL} from step {t}"),
        );
    out.push_str(&format!(
        "  {:8} {:8} weight of {what} at step {}; {above}\n",
        trace.environment,
        trace.model,
        at.join(", ")
    ));
}

/// The mean weight of each environment's own clusters
/// ([`clusters_of_robot`]) in the mixture of `system`'s model, and in the
/// unseen environment that of the new situation and of the heaviest
/// cluster.
fn write_own_cluster_weights(
    out: &mut String,
    results: &AdaptationResults,
    system: &AdaptationSystem,
    scenario: &Scenario,
) {
    let model = model_of(system).name();
    for e in &scenario.environments {
        let own = clusters_of_robot(system, e.robot);
        if let (Some(trace), false) = (results.weights_of(&e.name, model), own.is_empty()) {
            write_weight_of(out, trace, &own, &format!("its clusters {own:?}"));
        }
    }
    if let Some(trace) = scenario
        .unseen
        .as_ref()
        .and_then(|u| results.weights_of(&u.name, model))
    {
        let new = system.clusters.len();
        write_weight_of(out, trace, &[new], "the new situation");
        let last = trace.mean().last().cloned().unwrap_or_default();
        if let Some(c) = (0..new).max_by(|&a, &b| last[a].total_cmp(&last[b])) {
            write_weight_of(out, trace, &[c], &format!("its heaviest cluster [{c}]"));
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
        archive.set_label(e.episode.id, &e.label, &e.environment)?;
    }
    Ok(stored)
}

/// Fig. 17's update: a copy of the archive in `dir` with one episode of the
/// unseen environment added, clustered by [`UPDATE_SWEEPS`] sweeps from
/// `system`; the new system is saved as `dir/system-xy.sys` or
/// `dir/system-arc.sys`.
#[allow(clippy::too_many_arguments)]
fn update(
    db: &Path,
    inputs: &OfflineInputs,
    system: &AdaptationSystem,
    unseen: &ScenarioEnvironment,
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
    let added = offline::table1::generate(
        &inputs.kept,
        std::slice::from_ref(unseen),
        seed,
        threads,
        &|_| {},
    )?;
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
        likelihood_rows: None,
        from: Some(system.clone()),
        cancel: None,
        visits: dpmm::Visits::All,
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
        unseen.length.unwrap_or(0),
        UPDATE_SWEEPS,
        system.version,
        outcome.system.version,
        outcome.system.clusters.len(),
        path.display()
    ));
    Ok(outcome.system)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{EpisodeId, RepertoireId};

    fn system(assignment: &[(u32, u32)]) -> AdaptationSystem {
        AdaptationSystem {
            version: 1,
            representation: Representation::Arc,
            alpha: 1.0,
            kept_repertoire: RepertoireId(1),
            basis: 0,
            priors: 0,
            large_threshold: 30,
            clusters: Vec::new(),
            assignment: assignment
                .iter()
                .enumerate()
                .map(|(i, &(robot, c))| (EpisodeId::new(robot, 1, i as u64), c))
                .collect(),
            log_posterior: 0.0,
            sweeps: 0,
            seed: 0,
        }
    }

    #[test]
    fn an_environment_owns_every_cluster_it_is_the_majority_of() {
        // Table I's arc clustering: env 3 (robot 103) split 3 + 2, one env-4
        // episode (robot 104) with its three.
        let s = system(&[
            (103, 2),
            (103, 2),
            (103, 2),
            (104, 2),
            (103, 3),
            (103, 3),
            (104, 4),
            (104, 4),
            (101, 0),
            (102, 5),
            (101, 5),
            (105, u32::MAX),
        ]);
        assert_eq!(clusters_of_robot(&s, 103), vec![2, 3]);
        assert_eq!(clusters_of_robot(&s, 104), vec![4]);
        // A tie is nobody's majority.
        assert_eq!(clusters_of_robot(&s, 101), vec![0]);
        assert_eq!(clusters_of_robot(&s, 102), Vec::<usize>::new());
        // A dropped cluster's episode owns nothing.
        assert_eq!(clusters_of_robot(&s, 105), Vec::<usize>::new());
    }

    #[test]
    fn the_weight_line_sums_the_clusters_and_finds_where_it_stays_above_the_goal() {
        // Two repetitions, 21 steps, components (c0, c1, new): c0 + c1
        // passes 0.9 at step 3, dips at step 4, stays above from step 6.
        let step = |t: usize| match t {
            0..=2 => vec![0.2, 0.2, 0.6],
            4 | 5 => vec![0.4, 0.4, 0.2],
            _ => vec![0.5, 0.45, 0.05],
        };
        let trace = WeightTraces {
            environment: "env 3".into(),
            model: "dpmm-arc".into(),
            weights: vec![(0..21).map(step).collect(); 2],
        };
        let mut out = String::new();
        write_weight_of(&mut out, &trace, &[0, 1], "its clusters [0, 1]");
        assert!(
            out.contains("at step 5 0.800, 10 0.950, 20 0.950; above 0.9 from step 6"),
            "{out}"
        );
        out.clear();
        write_weight_of(&mut out, &trace, &[2], "the new situation");
        assert!(out.contains("never above 0.9"), "{out}");
    }
}
