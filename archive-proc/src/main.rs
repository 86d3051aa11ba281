//! `archive-proc`: the archive process. A thin command line over the
//! [`archive_proc`] library: serve episode uploads over iceoryx2, export and
//! inspect an episode archive.

use anyhow::{Context, Result};
use archive_proc::{Archive, ArchiveStats};
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The colearn archive: the durable store of the episodes robots upload.
///
/// An archive is one SQLite file (WAL mode: FILE-wal and FILE-shm appear
/// beside it while it is open). One process writes it (`serve`); `export`
/// and `stats` may read it at the same time.
#[derive(Debug, Parser)]
#[command(name = "archive-proc", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write every stored interaction as CSV, one row per interaction, in
    /// upload order: episode,robot,index,gait,dx,dy,yaw,v,omega,phi,collided.
    Export {
        /// The archive (must exist).
        #[arg(long, value_name = "FILE")]
        db: PathBuf,
        /// The CSV file to write (replaced atomically), or `-` for stdout.
        #[arg(long, value_name = "FILE.csv")]
        out: PathBuf,
    },
    /// Check the archive (full integrity check) and print its counts: episodes,
    /// interactions, collisions, robots, repertoire, time range.
    Stats {
        /// The archive (must exist).
        #[arg(long, value_name = "FILE")]
        db: PathBuf,
    },
    /// Answer the robots' episode uploads (iceoryx2 request-response), each
    /// after the episode is durably stored, until SIGTERM or SIGINT.
    Serve {
        /// The archive (created if missing).
        #[arg(long, value_name = "FILE")]
        db: PathBuf,
        /// Bind the archive to this repertoire: episodes of another
        /// repertoire, or with gait indices outside it, are refused.
        #[arg(long, value_name = "FILE.rep")]
        repertoire: Option<PathBuf>,
        /// Service namespace (the pipeline's).
        #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
        namespace: String,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A server logs every upload; the one-shot commands only problems.
    let default_level = match cli.command {
        Command::Serve { .. } => "info",
        _ => "warn",
    };
    ipc_ports::log::init(default_level);
    // The archive serves every robot of the namespace: robot 0 is "all".
    let _span = ipc_ports::log::process_span("archive", 0).entered();
    let result = match cli.command {
        Command::Export { db, out } => export(&db, &out),
        Command::Stats { db } => stats(&db),
        Command::Serve {
            db,
            repertoire,
            namespace,
        } => serve(db, repertoire, &namespace),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("archive-proc: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn serve(db: PathBuf, repertoire: Option<PathBuf>, namespace: &str) -> Result<()> {
    let repertoire = match repertoire {
        Some(path) => {
            let rep = dynamics::Repertoire::load(&path)?;
            let gaits = u32::try_from(rep.len()).context("repertoire too large")?;
            Some((dynamics::RepertoireId::of(&rep), gaits))
        }
        None => None,
    };
    archive_proc::serve::serve(&archive_proc::serve::ServeConfig {
        db,
        repertoire,
        names: ipc_types::ServiceNames::new(namespace, 0),
    })?;
    Ok(())
}

fn export(db: &Path, out: &Path) -> Result<()> {
    let archive = Archive::open_existing(db)?;
    if out == Path::new("-") {
        let rows = archive.export_csv(std::io::stdout().lock())?;
        eprintln!("{rows} interactions exported");
        return Ok(());
    }
    // Write beside the target, then rename: a reader never sees half a file.
    let file_name = out
        .file_name()
        .with_context(|| format!("{}: not a file name", out.display()))?;
    let mut tmp_name = file_name.to_os_string();
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = out.with_file_name(tmp_name);
    let result = (|| -> Result<u64> {
        let mut file = std::fs::File::create(&tmp)
            .with_context(|| format!("{}: cannot create", tmp.display()))?;
        let rows = archive.export_csv(&mut file)?;
        file.flush()
            .and_then(|()| file.sync_all())
            .with_context(|| format!("{}: cannot write", tmp.display()))?;
        std::fs::rename(&tmp, out).with_context(|| format!("{}: cannot replace", out.display()))?;
        Ok(rows)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    let rows = result?;
    println!(
        "{rows} interactions of {} episodes exported to {}",
        archive.count()?,
        out.display()
    );
    Ok(())
}

fn stats(db: &Path) -> Result<()> {
    let archive = Archive::open_existing(db)?;
    archive.verify()?;
    print!("{}", render_stats(db, &archive.stats()?));
    Ok(())
}

fn render_stats(db: &Path, s: &ArchiveStats) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "archive: {}", db.display());
    let _ = writeln!(out, "schema version: {}", s.schema_version);
    let _ = writeln!(out, "integrity: ok");
    let repertoire = match s.repertoire {
        None => "none yet".to_owned(),
        Some(b) => match b.gaits {
            Some(g) => format!("{} ({g} gaits)", b.id),
            None => format!("{} (gait count not bound)", b.id),
        },
    };
    let _ = writeln!(out, "repertoire: {repertoire}");
    let _ = writeln!(out, "episodes: {}", s.episodes);
    let _ = writeln!(
        out,
        "interactions: {} ({} collided)",
        s.interactions, s.collisions
    );
    if let Some((first, last)) = s.recorded_ms {
        let _ = writeln!(out, "recorded: {first} .. {last} (unix ms)");
    }
    if let Some(last) = s.last_stored_ms {
        let _ = writeln!(out, "last stored: {last} (unix ms)");
    }
    let _ = writeln!(out, "robots: {}", s.robots.len());
    for (robot, episodes, interactions) in &s.robots {
        let _ = writeln!(
            out,
            "  robot {robot}: {episodes} episodes, {interactions} interactions"
        );
    }
    out
}
