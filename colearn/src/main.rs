//! `colearn`: the user's entry point. It parses a command and hands it to
//! the crate whose job it is: the live pipeline to `supervisor`, the
//! in-process experiments to `experiments`, robots sharing an archive to
//! `fleet`, the offline chain to `offline`. What lives here is what only a
//! whole command needs: the paper report ([`paper`]) and the demo
//! ([`demo`]), the artifacts both build ([`artifacts`]) and their resumable
//! stages ([`stages`]); and the robot's tools ([`tools`]: execute, plot,
//! MAP-Elites, one offline stage, the simulator's bench), which were
//! `sim-proc`'s.

mod adapt;
mod artifacts;
mod demo;
mod gait_plot;
mod paper;
// Without the Rerun writer only the tests use the conversions.
#[cfg_attr(not(feature = "record"), allow(dead_code))]
mod record;
mod sim_bench;
mod tools;
mod uplink_bench;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "colearn",
    version,
    about = "Collaborative online adaptation of legged robots: experiments and pipeline"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Show the log (INFO and up) on the terminal; without it only warnings
    /// and errors join the command's own lines (RUST_LOG overrides both).
    /// A command with an output folder (demo, paper, fleet, run, maze,
    /// experiment) also writes its log at INFO to `OUT/colearn.log`; the
    /// spawned processes always log to their own log files.
    #[arg(short, long, global = true)]
    verbose: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The story in a few minutes: builds the quick artifacts if there are
    /// none (repertoire, offline chain, Table I's archive; about 4 minutes
    /// on 2 cores, once), then runs a small fleet of damaged robots through
    /// the live multi-process pipeline, sharing an archive of other robots'
    /// episodes and each alone, and prints the gain of sharing.
    Demo(demo::DemoArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Every figure (Fig. 7-19) and table (I, II) of the paper in one
    /// folder with an index.md beside the paper's numbers: builds or reuses
    /// each artifact (repertoire, offline chain, Table I's archive,
    /// clusterings), then runs the experiments. A progress line per stage;
    /// rerun the same command to resume.
    Paper(paper::PaperArgs),
    /// Robots that learn together: each its own simulator, learner and
    /// planner processes, one archive for all that stores every upload and
    /// re-clusters while they run; and, with --share off or both, the same
    /// robots each alone. Reports steps to the exit per episode both ways.
    Fleet(fleet::FleetArgs),
    /// The paper's experiments.
    #[command(subcommand)]
    Experiment(ExperimentCommand),
    /// The maze experiment as the live multi-process pipeline over iceoryx2
    /// (simulator, learner and planner processes); same options and table as `maze`.
    Run(experiments::maze_cli::RunArgs),
    /// Swap a process of a running pipeline (started by `colearn run` or
    /// `colearn demo`) for a fresh one: the new one starts beside the old,
    /// catches up, and only then is the old one stopped, so no control step
    /// is missed. Prints how it went; fails if the swap did not complete.
    Swap {
        /// learner or planner.
        role: supervisor::live::Role,
        /// The running pipeline's namespace.
        #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
        namespace: String,
        /// The robot whose process to swap (a fleet runs several in one
        /// namespace).
        #[arg(long, default_value_t = 1)]
        robot: u32,
        /// Give up waiting for the answer after this many seconds.
        #[arg(long, default_value_t = 120)]
        timeout: u64,
    },
    /// Navigate the U-maze (Fig. 12) from random starts and report Table II.
    Maze(experiments::maze_cli::MazeArgs),
    /// The whole offline chain (Sec. IV-A to IV-D): deployment baselines,
    /// distortions in the basis environments, the basis and its error
    /// filter, the gaits' coordinates, the prior samples with their held-out
    /// test, and Fig. 8-11. Stages whose output in OUT is current are
    /// skipped; a stopped run resumes. The last line reads
    /// `offline: s_xy=S s_arc=S kept=K/N priors=L`.
    Offline(offline::cli::ChainArgs),
    /// The paper's clustering data (Sec. V-D, Table I), or a scenario's:
    /// 50 episodes from four environments (or the scenario's), each
    /// interaction a random gait of the kept repertoire, stored in an
    /// archive through the store robots upload to, each labelled with its
    /// true environment (for evaluation only).
    Table1 {
        /// The offline directory (from `colearn offline`): its kept
        /// repertoire is the one the episodes use.
        #[arg(long)]
        offline: PathBuf,
        /// The archive to create or add to.
        #[arg(long)]
        out: PathBuf,
        /// Seed of the episodes' environments, lengths, gaits and
        /// perturbations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Threads (default: all cores). The result does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// The environments and their episode counts (a scenario file,
        /// `colearn scenario draw`; default Table I's).
        #[arg(long, value_name = "FILE.toml")]
        scenario: Option<PathBuf>,
    },
    /// Scenarios: sets of environments with their episode counts and an
    /// unseen one, as TOML files that `table1`, `experiment dynamics`,
    /// `experiment table2`, `fleet` and `paper` take with --scenario
    /// (Table I's is the default).
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// A fleet's private certificate authority and certificates, for robots
    /// that reach their archive across a network (`archive-proc serve
    /// --zenoh-listen`, `uplink-proc serve`): the CA, the archive's server
    /// certificate and one client certificate per robot (common name
    /// robot-ID), with a manifest the archive reads its access rules from.
    /// Refuses a directory that already holds a fleet.
    Certs {
        /// The directory to write (created if missing).
        #[arg(long, value_name = "DIR")]
        out: std::path::PathBuf,
        /// Robots: a certificate each, for ids FIRST..FIRST+N-1.
        #[arg(long)]
        robots: u32,
        /// The first robot's id (a fleet's robots start there).
        #[arg(long, default_value_t = fleet::FIRST_ROBOT)]
        first_robot: u32,
        /// The fleet's name (its key expressions' second segment).
        #[arg(long, default_value = archive_link::DEFAULT_FLEET)]
        fleet: String,
        /// The archive's host names and addresses, which robots check when
        /// they connect (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "localhost,127.0.0.1")]
        archive_host: Vec<String>,
    },
    /// One episode's interactions (an `archive-proc export` CSV) fed to a
    /// learner as the learner process is fed them: its predictions for
    /// every gait after each interaction, as CSV (and a mixture's weights).
    Adapt(adapt::AdaptArgs),
    /// The robot's tools: execute, plot, map-elites, repertoire, and one
    /// offline stage at a time (baseline, distortions, basis, priors).
    #[command(flatten)]
    Tool(tools::Tool),
}

#[derive(Subcommand, Debug)]
enum ScenarioCommand {
    /// Draw a random scenario: N environments of distinct damage states
    /// (intact among them or not), friction and torque from U(0.7, 1),
    /// episode counts Table I's 20, 10, 5 and 15 in random order, and an
    /// unseen environment whose damage none of them has.
    Draw {
        /// Seed of the draw.
        #[arg(long)]
        seed: u64,
        /// Environments (1 to 4: five damage states, one left for the
        /// unseen environment).
        #[arg(long, default_value_t = 4)]
        environments: usize,
        /// The file to write (`-` for standard output).
        #[arg(long, value_name = "FILE.toml")]
        out: PathBuf,
    },
    /// Check a scenario file and print it as the commands read it (without
    /// a file: Table I's).
    Show {
        /// The scenario file.
        file: Option<PathBuf>,
    },
}

#[derive(Subcommand, Debug)]
enum ExperimentCommand {
    /// How fast each learner's predictions of the whole repertoire approach
    /// what the gaits do (Sec. VI-B): one random interaction per step in
    /// each of Table I's environments and the unseen one, repeated; the
    /// error after each step, the mixture's weights; Fig. 14-16, and Fig. 17
    /// with --archive.
    Dynamics(experiments::adaptation_cli::DynamicsArgs),
    /// Table II (Sec. VI-C) and Fig. 18: every model through the maze from
    /// the same random starts in each of Table I's environments, in
    /// process on all cores (or, with --live, through the live pipeline);
    /// every measure over the episodes that reached the exit, the ratios to
    /// rte and the paper's figures beside them.
    Table2(experiments::table2::Table2Args),
    /// Every headline result over many random scenarios (`colearn scenario
    /// draw`): for each, its labelled archive, both clusterings, the
    /// dynamics experiment and the maze; the distribution over scenarios
    /// (median, quartiles, worst, a bootstrap interval of the median) with
    /// Table I's row beside it, and one scenario's variability over seeds.
    /// Resumable per scenario. The last line reads `generalization: K
    /// scenarios, xy ARI median A (worst W), misclassified <= 2 in N/K,
    /// dpmm-xy/rte steps median R`.
    Generalization(experiments::generalization::GeneralizationArgs),
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// The robot <-> archive link over zenoh on loopback, TCP against TLS:
    /// an upload's round trip for episodes of 10, 100 and 1,000
    /// interactions (p50, p99) beside the archive's commit alone,
    /// throughput with 1, 4 and 16 uplinks, and the time from a new system
    /// to N uplinks' learner services.
    Uplink(uplink_bench::UplinkBenchArgs),
    /// Simulation throughput on one core and on all cores, optionally
    /// beside MuJoCo's own Ant on the same gaits in the same run.
    Sim(tools::SimBenchArgs),
    /// One hop of every message type, and prediction tables of 753 and 10,000
    /// gaits, over iceoryx2 and over a Unix-socket + postcard baseline in the
    /// same run; receiver polling and woken by an event. The receiver runs in
    /// a second process.
    Ipc {
        /// A few samples only (seconds).
        #[arg(long)]
        quick: bool,
        /// Run the receiver in a thread instead of a second process.
        #[arg(long)]
        thread: bool,
        /// Do not pin sender and receiver to CPUs.
        #[arg(long)]
        no_pin: bool,
        /// Do not raise their priority (nice -20).
        #[arg(long)]
        no_priority: bool,
        /// Run them under SCHED_FIFO: the only way to see tail latencies on a
        /// machine shared with other work (it holds a CPU for seconds).
        #[arg(long)]
        realtime: bool,
    },
}

/// The log file of a command with an output folder, in that folder.
const LOG_FILE: &str = "colearn.log";

impl Command {
    /// The folder the command writes its results to, if it has one: its
    /// log goes there too.
    fn run_dir(&self) -> Option<PathBuf> {
        match self {
            Command::Demo(a) => Some(a.out.clone()),
            Command::Paper(a) => Some(a.dir()),
            Command::Fleet(a) => Some(a.out.clone()),
            Command::Run(a) => Some(a.out.clone()),
            Command::Maze(a) => Some(a.out.clone()),
            Command::Experiment(ExperimentCommand::Dynamics(a)) => Some(a.out.clone()),
            Command::Experiment(ExperimentCommand::Table2(a)) => Some(a.out.clone()),
            Command::Experiment(ExperimentCommand::Generalization(a)) => Some(a.out.clone()),
            Command::Offline(a) => Some(a.out.clone()),
            _ => None,
        }
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let log_file = cli.command.run_dir().map(|dir| dir.join(LOG_FILE));
    if let Err(e) = ipc_ports::log::init_with_file(
        if cli.verbose { "info" } else { "warn" },
        log_file.as_deref(),
    ) {
        tracing::warn!(
            "could not open the log file {}: {e}; the log goes to the terminal only",
            log_file.as_deref().unwrap_or(Path::new("")).display()
        );
    }
    let robot = match &cli.command {
        Command::Run(args) => args.robot,
        _ => 1,
    };
    let _span = ipc_ports::log::process_span("supervisor", robot).entered();
    // Refused before an hour's run, not after it.
    record::check_available(match &cli.command {
        Command::Run(a) => a.record.as_deref(),
        Command::Maze(a) => a.record.as_deref(),
        Command::Fleet(a) => a.record.as_deref(),
        _ => None,
    })?;
    match cli.command {
        Command::Tool(tool) => tools::run(tool)?,
        Command::Scenario(ScenarioCommand::Draw {
            seed,
            environments,
            out,
        }) => {
            let scenario =
                dynamics::Scenario::draw(seed, environments).map_err(anyhow::Error::msg)?;
            let text = scenario.to_toml();
            if out.as_os_str() == "-" {
                print!("{text}");
            } else {
                std::fs::write(&out, &text)
                    .with_context(|| format!("writing {}", out.display()))?;
                println!(
                    "{}: {} ({} episodes), unseen {}",
                    out.display(),
                    scenario.names(),
                    scenario.episodes(),
                    scenario.unseen.as_ref().map_or("none", |u| u.name.as_ref())
                );
            }
        }
        Command::Scenario(ScenarioCommand::Show { file }) => {
            print!(
                "{}",
                dynamics::Scenario::load_or_table1(file.as_deref())?.to_toml()
            );
        }
        Command::Bench(BenchCommand::Sim(args)) => tools::bench_sim(args)?,
        Command::Demo(args) => demo::run(&args)?,
        Command::Experiment(ExperimentCommand::Dynamics(args)) => {
            experiments::adaptation_cli::run(&args)?;
        }
        Command::Experiment(ExperimentCommand::Table2(args)) => {
            experiments::table2::run(&args)?;
        }
        Command::Experiment(ExperimentCommand::Generalization(args)) => {
            experiments::generalization::run(&args)?;
        }
        Command::Bench(BenchCommand::Uplink(args)) => print!("{}", uplink_bench::run(&args)?),
        Command::Bench(BenchCommand::Ipc {
            quick,
            thread,
            no_pin,
            no_priority,
            realtime,
        }) => {
            // The receiver is this same command re-run in a child process
            // (ipc_bench::run knows which side it is): nothing before it.
            let mut config = if quick {
                ipc_bench::BenchConfig::quick()
            } else {
                ipc_bench::BenchConfig::standard()
            };
            if thread {
                config.receiver = ipc_bench::ReceiverKind::Thread;
            }
            config.pin_cpus = !no_pin;
            config.raise_priority = !no_priority;
            config.realtime = realtime;
            let report = ipc_bench::run(&config)?;
            print!("{report}");
        }
        Command::Run(args) => {
            let results = experiments::maze_cli::run_live(&args)?;
            if let Some(path) = &args.record {
                record::write(path, record::Run::Results(&results))?;
            }
        }
        Command::Swap {
            role,
            namespace,
            robot,
            timeout,
        } => swap(role, &namespace, robot, timeout)?,
        Command::Certs {
            out,
            robots,
            first_robot,
            fleet,
            archive_host,
        } => {
            let last = first_robot
                .checked_add(robots)
                .context("--first-robot + --robots overflows a robot id")?;
            let certs = archive_link::FleetCerts::create(
                &out,
                archive_link::FleetManifest {
                    fleet,
                    robots: (first_robot..last).collect(),
                    archive_hosts: archive_host,
                },
            )?;
            println!(
                "wrote fleet {}'s CA, the archive's certificate and {robots} robots' \
                 (robot-{first_robot} ...) in {}; keep ca.key offline",
                certs.manifest().fleet,
                out.display()
            );
        }
        Command::Adapt(args) => adapt::run(&args)?,
        Command::Offline(args) => offline::cli::run_chain(&args)?,
        Command::Paper(args) => paper::run(&args)?,
        Command::Fleet(args) => {
            let started = std::time::SystemTime::now();
            let outcome = fleet::run(&args)?;
            println!("{}", outcome.report);
            println!(
                "wrote {}, fleet.csv and fleet.png",
                args.out.join("fleet.md").display()
            );
            if let Some(path) = &args.record {
                record::write(path, record::Run::Fleet(&outcome, started))?;
            }
        }
        Command::Table1 {
            offline,
            out,
            seed,
            threads,
            scenario,
        } => {
            let scenario = dynamics::Scenario::load_or_table1(scenario.as_deref())?;
            let threads = threads.unwrap_or_else(parallel::default_threads);
            println!(
                "{}",
                experiments::labelled_archive::build(&offline, &out, &scenario, seed, threads)?
            );
        }
        Command::Maze(args) => {
            let results = experiments::maze_cli::run_maze(&args)?;
            if let Some(path) = &args.record {
                record::write(path, record::Run::Results(&results))?;
            }
        }
    }
    Ok(())
}

/// `colearn swap`.
fn swap(role: supervisor::live::Role, namespace: &str, robot: u32, timeout: u64) -> Result<()> {
    use ipc_types::SwapOutcome;
    anyhow::ensure!(
        role.swappable(),
        "only the learner and the planner can be swapped, not the {}",
        role.name()
    );
    let ports = ipc_ports::Ports::new(ipc_types::ServiceNames::new(namespace, robot))?;
    eprintln!(
        "swap: asking robot {robot}'s pipeline in namespace {namespace:?} to swap its {}",
        role.name()
    );
    let reply = ipc_ports::control::request_swap(
        &ports,
        role.process_role(),
        std::time::Duration::from_secs(timeout),
    )?;
    let at = format!(
        "episode {} step {}",
        reply.header.episode, reply.header.step
    );
    match reply.outcome() {
        Some(SwapOutcome::Done) => {
            println!(
                "swapped the {}: process {} replaced process {} at {at}, no step missed",
                role.name(),
                reply.new_pid,
                reply.old_pid
            );
            Ok(())
        }
        Some(SwapOutcome::Busy) => anyhow::bail!("another swap is under way; try again after it"),
        Some(SwapOutcome::NotSwappable) => {
            anyhow::bail!("the pipeline refused: {} cannot be swapped", role.name())
        }
        Some(SwapOutcome::Failed) => anyhow::bail!(
            "the new {} did not catch up (see the run's logs); process {} keeps running",
            role.name(),
            reply.old_pid
        ),
        Some(SwapOutcome::RunEnded) => anyhow::bail!("the run ended before the swap completed"),
        None => anyhow::bail!("the supervisor sent an unknown outcome {}", reply.outcome),
    }
}
