//! `planner-proc`: the gait chooser of one robot in the live pipeline.

use anyhow::Result;
use clap::Parser;
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use planner_proc::cli::PlannerArgs;
use planner_proc::{Maze, Planner};

fn main() -> Result<()> {
    let cli = PlannerArgs::parse();
    ipc_ports::log::init("info");
    let _span = ipc_ports::log::process_span("planner", cli.robot).entered();
    anyhow::ensure!(cli.gaits > 0, "--gaits must be at least 1");
    let planner = Planner::new(Maze::paper(), cli.planner.config())?;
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
