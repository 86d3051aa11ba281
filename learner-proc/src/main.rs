//! `learner-proc`: the online learner of one robot in the live pipeline.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use dynamics::Repertoire;
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use learner_proc::Model;

/// Learns the robot's dynamics from its interactions and publishes a
/// prediction table after every one (spawned by `colearn run`).
#[derive(Parser, Debug)]
#[command(name = "learner-proc", version)]
struct Cli {
    /// The repertoire file.
    #[arg(long)]
    repertoire: PathBuf,
    /// The model.
    #[arg(long, value_enum, default_value = "rte")]
    model: Model,
    /// Most interactions one episode may have.
    #[arg(long, default_value_t = 1024)]
    capacity: usize,
    /// Robot id.
    #[arg(long, default_value_t = 1)]
    robot: u32,
    /// Service namespace (one per run).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    namespace: String,
    /// A directory to write per-step timestamps to when stopped, for
    /// latency (as ROLE-PID.csv: a restarted or swapped process has its own).
    #[arg(long)]
    timings: Option<PathBuf>,
    /// Poll for the next interaction from shortly before it is due instead
    /// of sleeping until woken: only for a learner with a CPU it does not
    /// share with the simulator (`colearn run --cpus poll` decides).
    #[arg(long)]
    poll: bool,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    ipc_ports::log::init("info");
    let _span = ipc_ports::log::process_span("learner", cli.robot).entered();
    let repertoire = Repertoire::load(&cli.repertoire)?;
    let mut learner = cli.model.learner(&repertoire, cli.capacity)?;
    let ports = Ports::new(ServiceNames::new(&cli.namespace, cli.robot))?;
    // Runs until asked to stop (SIGTERM or SIGINT).
    let timings = learner_proc::serve::serve(
        &ports,
        learner.as_mut(),
        cli.poll.then(ipc_ports::spin::PollPolicy::default),
        || !ports.stop_requested(),
    )?;
    if let Some(dir) = &cli.timings {
        let path = dir.join(format!("learner-{}.csv", std::process::id()));
        timings.write(&path, ["interaction_received_ns", "table_sent_ns"])?;
    }
    Ok(())
}
