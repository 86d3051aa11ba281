//! One logging path for every process: `tracing` to stderr (the supervisor
//! appends each child's stderr to its log file), filtered by `RUST_LOG`, with
//! the process's role and robot on every line. A command that tells a story
//! on the terminal (`colearn demo`, `paper`, `fleet`) keeps its log out of
//! it: [`init_with_file`] writes the log to the run's own file and only
//! warnings to the terminal.

use std::path::Path;
use std::sync::Mutex;

use tracing::Span;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

/// The level a run's log file records unless `RUST_LOG` says otherwise.
pub const FILE_LEVEL: &str = "info";

fn filter(default_level: &str) -> EnvFilter {
    EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_level))
}

/// As [`init`] at `terminal_level` on stderr, and, with `file`, every line
/// at [`FILE_LEVEL`] (or `RUST_LOG`) appended to `file` as well (created
/// with its folder). Returns the error of opening the file; the terminal's
/// log is installed either way.
pub fn init_with_file(terminal_level: &str, file: Option<&Path>) -> std::io::Result<()> {
    let opened = file
        .map(|f| {
            if let Some(dir) = f.parent() {
                std::fs::create_dir_all(dir)?;
            }
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(f)
        })
        .transpose();
    let (file, error) = match opened {
        Ok(file) => (file, None),
        Err(e) => (None, Some(e)),
    };
    let terminal = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .with_filter(filter(terminal_level));
    let file = file.map(|f| {
        tracing_subscriber::fmt::layer()
            .with_writer(Mutex::new(f))
            .with_ansi(false)
            .with_target(false)
            .with_filter(filter(FILE_LEVEL))
    });
    // A second call (tests that start a process twice) keeps the first.
    let _ = tracing_subscriber::registry()
        .with(terminal)
        .with(file)
        .try_init();
    error.map_or(Ok(()), Err)
}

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
