//! One logging path for every process: `tracing` to stderr (the supervisor
//! appends each child's stderr to its log file), filtered by `RUST_LOG`, with
//! the process's role and robot on every line.

use tracing::Span;

/// Installs the process's log subscriber: `RUST_LOG` if set, else
/// `default_level` (e.g. `"info"`). Colour codes only on a terminal, never in
/// a log file. Call once, first thing in `main`.
pub fn init(default_level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    // A second call (tests that start a process twice) keeps the first.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}

/// The span that names a process in every line it logs:
/// `process{role="learner" robot=1}: ...`. Enter it in `main` (and in each
/// thread the process starts, with a clone) for the process's lifetime.
pub fn process_span(role: &str, robot: u32) -> Span {
    tracing::info_span!("process", role, robot)
}
