//! `colearn maze` and `colearn run`: the maze experiment in process on all
//! cores, and the same episodes through the live pipeline (one process per
//! role, spawned and supervised by `supervisor`), each printing Table II's
//! measures and writing the same files.

use std::path::PathBuf;

use anyhow::Result;
use sim_proc::cli::EpisodeArgs;
use supervisor::live;

use crate::experiment::{self, MazeExperiment, Model};
use crate::report;

/// The options of `colearn maze`.
#[derive(clap::Args, Clone, Debug)]
pub struct MazeArgs {
    #[command(flatten)]
    pub episodes: EpisodeArgs,
    /// Models to compare, comma-separated (each over the same starts).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "rte")]
    pub model: Vec<Model>,
    /// Directory for the CSV files and figures.
    #[arg(long, default_value = "out/maze")]
    pub out: PathBuf,
    /// Threads running episodes (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// An adaptation system of the mixture models (from `archive-proc
    /// cluster`), one per representation: `--system XY.sys --system
    /// ARC.sys` for dpmm-xy and dpmm-arc; with it, --offline.
    #[arg(long = "system", value_name = "SYSTEM", requires = "offline")]
    pub systems: Vec<PathBuf>,
    /// The offline directory the systems belong to (basis, priors); the
    /// repertoire must be its kept repertoire (DIR/kept.rep).
    #[arg(long, value_name = "DIR", requires = "systems")]
    pub offline: Option<PathBuf>,
    /// Also write a Rerun recording of the run to FILE (open it with
    /// `rerun FILE`): the maze, each robot's poses, paths and predicted
    /// arcs, collisions, the mixture weights over steps. Needs colearn
    /// built with `--features record`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
}

/// The options of `colearn run`.
#[derive(clap::Args, Clone, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub episodes: EpisodeArgs,
    /// The learner's model.
    #[arg(long, value_enum, default_value = "rte")]
    pub model: Model,
    /// For dpmm-xy and dpmm-arc: the offline directory whose basis and priors the adaptation
    /// systems use (the repertoire must be its kept repertoire).
    #[arg(long, value_name = "DIR")]
    pub offline: Option<PathBuf>,
    /// For dpmm-xy and dpmm-arc: the adaptation system (of its representation) the learner starts with (a
    /// newer one the archive publishes is taken at the next episode).
    #[arg(long, value_name = "SYSTEM", requires = "offline")]
    pub system: Option<PathBuf>,
    /// Directory for the records, logs, CSV files and figures.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Fail the run after this many seconds.
    #[arg(long, default_value_t = 3600)]
    pub timeout: u64,
    /// The episode archive the robot uploads to (default: OUT/archive.db).
    /// It is kept across runs: each run adds its episodes.
    #[arg(long, value_name = "FILE")]
    pub archive: Option<PathBuf>,
    /// The iceoryx2 namespace of the pipeline (one run per namespace;
    /// `colearn swap` finds the run by it).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// The robot's id: its services' names and its episodes' ids.
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// Fault injection: SIGKILL ROLE (sim, learner, planner or archive)
    /// after that many robot states, and restart it at once or after
    /// SECONDS; it catches up (the simulator resumes from its journal)
    /// and nothing is lost. Repeatable.
    #[arg(long, value_name = "ROLE@STATES[+SECONDS]")]
    pub kill: Vec<live::Kill>,
    /// Swap ROLE (learner or planner) for a fresh process after that many
    /// robot states, without missing a step. Repeatable.
    #[arg(long, value_name = "ROLE@STATES")]
    pub swap: Vec<live::Swap>,
    /// one: the simulator, learner and planner share one CPU, woken by
    /// events, so every hop is a context switch rather than the wake-up
    /// of an idle CPU; poll: the simulator and planner on one CPU and the
    /// learner on another, each polling for the message it is due
    /// (lower median, but a worse tail on a shared VM and more CPU
    /// time); none: the OS places every process. With one and poll the
    /// archive and the supervisor keep off the learner's CPU.
    #[arg(long, default_value = "one", value_name = "one|poll|none")]
    pub cpus: live::PlacementChoice,
    /// Also write a Rerun recording of the run to FILE (open it with
    /// `rerun FILE`): the maze, each robot's poses, paths and predicted
    /// arcs, collisions, the mixture weights over steps. Needs colearn
    /// built with `--features record`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
}

/// Runs `colearn maze`; gives back every model's results.
pub fn run_maze(args: &MazeArgs) -> Result<Vec<report::ModelResults>> {
    let MazeArgs {
        episodes: e,
        model,
        out,
        threads,
        systems,
        offline,
        record: _,
    } = args.clone();
    let (rep, environment) = e.load()?;
    let mixtures = match offline {
        Some(dir) => crate::adaptation_cli::mixtures_of(&dir, &systems, &model)?,
        None => Vec::new(),
    };
    let (starts, seed) = (e.starts, e.env.seed);
    let experiment = MazeExperiment {
        environment,
        models: model,
        starts,
        max_steps: e.max_steps,
        seed,
        threads: threads.unwrap_or_else(parallel::default_threads),
        mixtures,
        rte: learner_proc::RteConfig::default(),
        planner: planner_proc::PlannerConfig::default(),
        variance_scales: Vec::new(),
    };
    progress::line(&format!(
        "maze: {} gaits, environment {environment}, {starts} starts x {} models, seed {seed}",
        rep.len(),
        experiment.models.len()
    ));
    let bar = progress::Progress::new(
        "maze",
        "episodes",
        (starts * experiment.models.len()) as u64,
    );
    let results = experiment::run(&experiment, &rep, &|| bar.inc(1))?;
    bar.finish();
    println!("{}", report::table(&results, &maze::Maze::paper()));

    experiment::write_outputs(&results, &out)?;
    Ok(results)
}

/// Runs `colearn run`; gives back the robot's results.
pub fn run_live(args: &RunArgs) -> Result<Vec<report::ModelResults>> {
    let RunArgs {
        episodes: e,
        model,
        offline,
        system,
        out,
        timeout,
        archive,
        namespace,
        robot,
        kill,
        swap,
        cpus,
        record: _,
    } = args.clone();
    let (rep, environment) = e.load()?;
    // Refused before any process starts (the simulator would refuse it too).
    sim_proc::serve::check_step_budget(e.max_steps)?;

    let placement = cpus.resolve();
    tracing::info!("{placement}");
    tracing::info!(
        "{} gaits, environment {environment}, {} starts, model {}, seed {}; processes log to {}",
        rep.len(),
        e.starts,
        model.name(),
        e.env.seed,
        out.display()
    );
    let (episodes, events) = live::run(&live::LiveRun {
        repertoire: e.repertoire.clone(),
        gaits: rep.len(),
        environment: e.env,
        model,
        mixture: offline.map(|offline| live::MixtureFiles { offline, system }),
        starts: e.starts,
        max_steps: e.max_steps,
        robot,
        out: out.clone(),
        archive: live::ArchiveChoice::Own(archive.unwrap_or_else(|| out.join("archive.db"))),
        namespace,
        timeout: std::time::Duration::from_secs(timeout),
        kills: kill,
        swaps: swap,
        placement,
        planner: planner_proc::PlannerKind::Colearn,
        network: None,
    })?;
    for (role, at) in &events.restarts {
        println!("restarted the {role} after {at} robot states");
    }
    print_uploads(&out)?;
    let latency = supervisor::latency::measure(&out.join("timings"))?;
    print!("{}", supervisor::latency::table(&latency));
    supervisor::latency::write_csv(&latency, &out.join("latency.csv"))?;
    println!("wrote {}", out.join("latency.csv").display());
    for (role, at) in &events.swaps {
        println!("swapped the {role}; the old one stopped after {at} robot states");
    }
    for (role, why) in &events.failed_swaps {
        println!("swap of the {role} given up: {why}");
    }
    let weights = learner_proc::weights_log::read_weights(&out.join(live::WEIGHTS_LOG))?;
    let results = vec![report::ModelResults {
        model: model.name().to_string(),
        episodes,
        weights,
    }];
    println!("{}", report::table(&results, &maze::Maze::paper()));
    experiment::write_outputs(&results, &out)?;
    Ok(results)
}

/// Prints how the run's episode uploads went.
fn print_uploads(out: &std::path::Path) -> Result<()> {
    let (stored, resent, rejected) = live::upload_summary(out)?;
    println!(
        "archive: {stored} episodes stored ({resent} sent more than once), {rejected} rejected; log {}",
        out.join("archive.log").display()
    );
    Ok(())
}
