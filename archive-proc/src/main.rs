//! `archive-proc`: the archive process. A thin command line over the
//! [`archive_proc`] library: serve episode uploads over iceoryx2, export and
//! inspect an episode archive.

use anyhow::{Context, Result};
use archive_proc::cli::Repr;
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
    /// Cluster the archive's episodes by dynamics (collapsed Gibbs sampling
    /// of a Dirichlet-process mixture of GPs, Sec. IV-D) into an adaptation
    /// system, with a report against the episodes' labels if they have any.
    /// The last line reads `cluster: REPR E episodes, C clusters,
    /// misclassified M, ARI A`.
    Cluster(ClusterArgs),
    /// Draw Fig. 13: the labelled episodes by cluster, one panel per
    /// adaptation system (e.g. the xy and the arc clustering).
    Fig13 {
        /// The archive.
        #[arg(long, value_name = "FILE")]
        db: PathBuf,
        /// The offline directory.
        #[arg(long, value_name = "DIR")]
        offline: PathBuf,
        /// The adaptation systems to draw.
        #[arg(long = "system", value_name = "SYSTEM", required = true)]
        systems: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
    /// Measure the archive's clustering at a fleet's scale on synthetic
    /// archives of many environments: the likelihood table, one full sweep,
    /// an update of new episodes (rows, incremental sweeps, refits,
    /// publish), peak memory and the ARI against the generating
    /// environments, beside the exact update where it can finish. The last
    /// line reads `bench-cluster: E episodes, update U s, sweep S s, peak M
    /// MiB, ARI A` for the largest archive.
    BenchCluster {
        /// Archive sizes (episodes), comma-separated, in increasing order.
        #[arg(long, value_delimiter = ',', default_value = "1000,10000")]
        episodes: Vec<usize>,
        /// Generate from the simulator's environments: every other prior
        /// sample of this offline directory (`colearn offline --out DIR`)
        /// generates episodes on its basis, the others are the prior.
        /// Without it, random environments on a random basis.
        #[arg(long, value_name = "DIR")]
        offline: Option<PathBuf>,
        /// Environments generating the archive (at most half the offline
        /// directory's prior samples).
        #[arg(long, default_value_t = 16)]
        environments: usize,
        /// New episodes of the update.
        #[arg(long, default_value_t = 100)]
        new_episodes: usize,
        /// Sweeps of the update (Fig. 17: 20).
        #[arg(long, default_value_t = dpmm::gibbs::UPDATE_SWEEPS)]
        update_sweeps: usize,
        /// Also run the exact update (the whole table, full sweeps, whole
        /// refits) on archives up to this many episodes.
        #[arg(long, default_value_t = 10_000)]
        exact_up_to: usize,
        /// Split-merge proposals per incremental sweep (the archive's
        /// default: none).
        #[arg(long, default_value_t = 0)]
        split_merge: usize,
        /// Seed of the archives and the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write a synthetic archive for a fleet's seed at scale: episodes drawn
    /// from the simulator's environments' fitted models (every other prior
    /// sample of the offline directory; `bench-cluster --offline`'s
    /// archives), stored as robots upload them and labelled with their
    /// environment. Only (dx, dy) is drawn: for the xy representation.
    SynthArchive {
        /// The offline directory (`colearn offline --out DIR`).
        #[arg(long, value_name = "DIR")]
        offline: PathBuf,
        /// Episodes to store.
        #[arg(long, default_value_t = 10_000)]
        episodes: usize,
        /// Generating environments (at most half the prior samples).
        #[arg(long, default_value_t = 16)]
        environments: usize,
        /// Seed of the draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The archive to create (must not exist).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Answer the robots' episode uploads (iceoryx2 request-response), each
    /// after the episode is durably stored, until SIGTERM or SIGINT.
    Serve(archive_proc::cli::ServeArgs),
}

/// `archive-proc cluster`.
#[derive(Debug, clap::Args)]
struct ClusterArgs {
    /// The archive (must exist).
    #[arg(long, value_name = "FILE")]
    db: PathBuf,
    /// The offline directory (`colearn offline --out DIR`): kept
    /// repertoire, basis and prior samples.
    #[arg(long, value_name = "DIR")]
    offline: PathBuf,
    /// The dynamics representation: xy (displacement, 2 GPs) or arc (3 GPs).
    #[arg(long, value_enum, default_value_t = Repr::Xy)]
    representation: Repr,
    /// Where to write the adaptation system.
    #[arg(long, value_name = "SYSTEM")]
    out: PathBuf,
    /// Directory of the report (default: OUT with `.report` appended).
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Gibbs sweeps (Sec. V-D: 200; with --from, the sweeps added).
    #[arg(long, default_value_t = dpmm::gibbs::SWEEPS)]
    sweeps: usize,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// CRP concentration alpha (Sec. V-D: 1).
    #[arg(long, default_value_t = dpmm::gibbs::ALPHA)]
    alpha: f64,
    /// Interactions that make a cluster large (Eq. 46; Sec. V-D: 30).
    #[arg(long, default_value_t = dpmm::gibbs::LARGE_THRESHOLD)]
    large_threshold: usize,
    /// Write every episode's log likelihood under every prior sample here
    /// (rows: episodes with their ids; columns: samples).
    #[arg(long, value_name = "FILE.csv")]
    export_likelihoods: Option<PathBuf>,
    /// Reuse the likelihood rows persisted in this file and add the ones
    /// computed (made if missing; replaced if it holds other offline
    /// inputs' rows). A serving archive keeps its rows in
    /// `SYSTEMS/likelihoods-xy.rows` (or `-arc`): clustering a seed archive
    /// with that file spares the served archive's first update the table.
    #[arg(long, value_name = "FILE.rows")]
    likelihood_rows: Option<PathBuf>,
    /// Start from this system's configuration and place the episodes it
    /// does not know (incremental clustering; e.g. --sweeps 20).
    #[arg(long, value_name = "SYSTEM")]
    from: Option<PathBuf>,
    /// Threads for the likelihood table (default: all cores). The result
    /// does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

fn bench_cluster(
    offline: Option<&std::path::Path>,
    environments: usize,
    config: archive_proc::cluster_bench::BenchConfig,
) -> Result<()> {
    use archive_proc::synthetic::Generator;
    anyhow::ensure!(
        environments >= 2,
        "--environments {environments}: at least 2"
    );
    anyhow::ensure!(
        config.sizes.windows(2).all(|w| w[0] < w[1]) && !config.sizes.is_empty(),
        "--episodes must be increasing sizes"
    );
    let generator = match offline {
        Some(dir) => {
            let inputs = archive_proc::cluster::OfflineInputs::load(dir)?;
            Generator::offline(&inputs, environments)?
        }
        None => Generator::synthetic(environments, config.seed)?,
    };
    archive_proc::cluster_bench::run(&generator, &config)
}

fn synth_archive(
    offline: &Path,
    episodes: usize,
    environments: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    anyhow::ensure!(episodes > 0, "--episodes: at least 1");
    anyhow::ensure!(
        environments >= 1,
        "--environments {environments}: at least 1"
    );
    let inputs = archive_proc::cluster::OfflineInputs::load(offline)?;
    let generator = archive_proc::synthetic::Generator::offline(&inputs, environments)?;
    let bar = progress::Progress::new("synth-archive", "episodes", episodes as u64);
    let written = archive_proc::synthetic::write_archive(
        &generator,
        &inputs,
        episodes,
        seed,
        out,
        &|done| bar.set_position(done as u64),
    )?;
    bar.finish();
    println!("{}", generator.description);
    println!(
        "synth-archive: {} episodes, {} interactions, {} environments -> {}",
        written.episodes,
        written.interactions,
        written.environments,
        out.display()
    );
    Ok(())
}

fn cluster(args: &ClusterArgs) -> Result<()> {
    let from = match &args.from {
        Some(p) => Some(dynamics::artifact::load::<dynamics::AdaptationSystem>(p)?),
        None => None,
    };
    let options = archive_proc::cluster::ClusterOptions {
        representation: args.representation.into(),
        gibbs: dpmm::GibbsConfig {
            alpha: args.alpha,
            sweeps: args.sweeps,
            large_threshold: args.large_threshold,
            seed: args.seed,
        },
        threads: args.threads.unwrap_or_else(parallel::default_threads),
        export_likelihoods: args.export_likelihoods.clone(),
        likelihood_rows: args.likelihood_rows.clone(),
        from,
        cancel: None,
        visits: dpmm::Visits::All,
    };
    let report_dir = args
        .report
        .clone()
        .unwrap_or_else(|| archive_proc::cluster_report::default_report_dir(&args.out));
    let text = archive_proc::cluster_report::cluster_archive(
        &args.db,
        &args.offline,
        &options,
        &args.out,
        &report_dir,
    )?
    .text;
    // The summary line stays last (scripts read it).
    let (body, last) = text
        .trim_end()
        .rsplit_once('\n')
        .unwrap_or(("", text.trim_end()));
    println!("{body}");
    println!("report in {}", report_dir.display());
    println!("{last}");
    Ok(())
}

fn fig13(db: &Path, offline: &Path, systems: &[PathBuf], out: &Path) -> Result<()> {
    archive_proc::cluster_report::fig13_of(db, offline, systems, out)?;
    println!("wrote {}", out.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A server logs every upload; the one-shot commands only problems.
    let default_level = match cli.command {
        Command::Serve(_) => "info",
        _ => "warn",
    };
    ipc_ports::log::init(default_level);
    // The archive serves every robot of the namespace: robot 0 is "all".
    let _span = ipc_ports::log::process_span("archive", 0).entered();
    let result = match cli.command {
        Command::Export { db, out } => export(&db, &out),
        Command::Stats { db } => stats(&db),
        Command::Cluster(args) => cluster(&args),
        Command::Fig13 {
            db,
            offline,
            systems,
            out,
        } => fig13(&db, &offline, &systems, &out),
        Command::BenchCluster {
            episodes,
            offline,
            environments,
            new_episodes,
            update_sweeps,
            exact_up_to,
            split_merge,
            seed,
            threads,
        } => bench_cluster(
            offline.as_deref(),
            environments,
            archive_proc::cluster_bench::BenchConfig {
                sizes: episodes,
                new_episodes,
                update_sweeps,
                exact_up_to,
                split_merge,
                threads: threads.unwrap_or_else(parallel::default_threads),
                seed,
            },
        ),
        Command::SynthArchive {
            offline,
            episodes,
            environments,
            seed,
            out,
        } => synth_archive(&offline, episodes, environments, seed, &out),
        Command::Serve(args) => {
            let recluster = args.recluster();
            match args.net() {
                Ok(net) => serve(args.db, args.repertoire, &args.namespace, recluster, net),
                Err(e) => Err(e.into()),
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("archive-proc: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn serve(
    db: PathBuf,
    repertoire: Option<PathBuf>,
    namespace: &str,
    recluster: Option<archive_proc::recluster::ReclusterConfig>,
    net: Option<archive_proc::net::NetConfig>,
) -> Result<()> {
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
        recluster,
        net,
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
