//! `sim-proc`: the simulator process of one robot in the live pipeline
//! (`sim-proc serve`, spawned by the supervisor).
//!
//! Its tooling subcommands (execute, plot, map-elites, repertoire,
//! baseline, distortions, basis, priors, bench) moved to `colearn`; for one
//! release the old spellings are forwarded to the `colearn` binary beside
//! this one, with a warning, so that scripts keep working.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "sim-proc",
    version,
    about = "The simulator process: the robot's world in the live pipeline (spawned by `colearn run`)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the robot's world in the live pipeline (spawned by `colearn run`).
    Serve(sim_proc::cli::ServeArgs),
}

/// The subcommands that moved to `colearn`, and their new spelling there.
const MOVED: [(&str, &[&str]); 9] = [
    ("execute", &["execute"]),
    ("plot", &["plot"]),
    ("map-elites", &["map-elites"]),
    ("repertoire", &["repertoire"]),
    ("baseline", &["baseline"]),
    ("distortions", &["distortions"]),
    ("basis", &["basis"]),
    ("priors", &["priors"]),
    ("bench", &["bench", "sim"]),
];

fn main() -> ExitCode {
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(moved) = args
        .get(1)
        .and_then(|a| a.to_str())
        .and_then(|a| MOVED.iter().find(|(old, _)| *old == a))
    {
        return forward(moved, &args[2..]);
    }
    match serve(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim-proc: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn serve(cli: Cli) -> Result<()> {
    ipc_ports::log::init("info");
    let Command::Serve(args) = cli.command;
    let config = args.config()?;
    let _span = ipc_ports::log::process_span("simulator", args.robot).entered();
    let records = sim_proc::serve::serve(&config)?;
    tracing::info!(
        "{} episodes done, records in {}",
        records.len(),
        config.results.display()
    );
    Ok(())
}

/// Runs `colearn NEW...` (beside this executable) with the rest of the
/// arguments, in place of this process.
fn forward((old, new): &(&str, &[&str]), rest: &[std::ffi::OsString]) -> ExitCode {
    use std::os::unix::process::CommandExt as _;
    let colearn = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join("colearn")))
        .unwrap_or_else(|| "colearn".into());
    eprintln!(
        "sim-proc {old} is now `colearn {}`; forwarding (the old spelling goes in the next release)",
        new.join(" ")
    );
    let error = std::process::Command::new(&colearn)
        .args(*new)
        .args(rest)
        .exec();
    eprintln!("sim-proc: cannot run {}: {error}", colearn.display());
    ExitCode::FAILURE
}
