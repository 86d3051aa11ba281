//! `uplink-proc`: a robot's link to an archive on another host. A thin
//! command line over the [`uplink_proc`] library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The colearn uplink: on a robot's host, the archive's upload and
/// adaptation-system services, forwarded over zenoh to an archive on
/// another host (`archive-proc serve --zenoh-listen`).
///
/// Each episode the robot uploads is spooled (synced to disk) before the
/// robot is told it is stored, then sent until the archive answers "stored"
/// or "already had"; an uplink that is killed sends what its spool holds
/// when it starts again. Mutual TLS with the fleet's certificates
/// (`colearn certs`) unless --insecure.
#[derive(Debug, Parser)]
#[command(name = "uplink-proc", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Serve one robot until SIGTERM or SIGINT.
    Serve(uplink_proc::UplinkArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    ipc_ports::log::init("info");
    let Command::Serve(args) = cli.command;
    let _span = ipc_ports::log::process_span("uplink", args.robot).entered();
    let result = args
        .config()
        .map_err(anyhow::Error::from)
        .and_then(|config| uplink_proc::serve(&config));
    match result {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uplink-proc: {e:#}");
            ExitCode::FAILURE
        }
    }
}
