//! `planner-proc`: the gait chooser of one robot in the live pipeline.

use anyhow::Result;
use clap::Parser;
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use planner_proc::{Maze, Planner, PlannerConfig};

/// Chooses the next gait from the latest prediction table and robot state,
/// and commands it (spawned by `colearn run`).
#[derive(Parser, Debug)]
#[command(name = "planner-proc", version)]
struct Cli {
    /// Gaits in the repertoire (tables of any other length are refused).
    #[arg(long)]
    gaits: usize,
    /// Robot id.
    #[arg(long, default_value_t = 1)]
    robot: u32,
    /// Service namespace (one per run).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    namespace: String,
    /// A directory to write per-step timestamps to when stopped, for
    /// latency (as ROLE-PID.csv: a restarted or swapped process has its own).
    #[arg(long)]
    timings: Option<std::path::PathBuf>,
    /// Poll for the next prediction table from shortly before it is due
    /// instead of sleeping until woken (`colearn run --cpus poll` decides).
    #[arg(long)]
    poll: bool,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    ipc_ports::log::init("info");
    let _span = ipc_ports::log::process_span("planner", cli.robot).entered();
    anyhow::ensure!(cli.gaits > 0, "--gaits must be at least 1");
    let planner = Planner::new(Maze::paper(), PlannerConfig::default())?;
    let ports = Ports::new(ServiceNames::new(&cli.namespace, cli.robot))?;
    // Runs until asked to stop (SIGTERM or SIGINT).
    let timings = planner_proc::serve::serve(
        &ports,
        &planner,
        cli.gaits,
        cli.poll.then(ipc_ports::spin::PollPolicy::default),
        || !ports.stop_requested(),
    )?;
    if let Some(dir) = &cli.timings {
        let path = dir.join(format!("planner-{}.csv", std::process::id()));
        timings.write(&path, ["table_received_ns", "command_sent_ns"])?;
    }
    Ok(())
}
