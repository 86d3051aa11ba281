//! Measurement: where a serving archive's update goes, phase by phase, as
//! `archive-proc serve`'s worker runs it (`recluster::work`, with serve's
//! default settings: [`ReclusterConfig::options`], one thread): read the
//! archive and its likelihood rows, sweep from the previous system, refit.
//!
//! `update_phases DB OFFLINE SYSTEM.sys [ROWS]`: the view is built over DB
//! (with the rows file ROWS, if given, reused and extended), then clustered
//! incrementally from SYSTEM as the worker's next update would be (a
//! restarted archive's: cold), then once more from that update's system
//! with nothing new (warm: the statistics and churn kept).
use std::path::Path;
use std::time::Instant;

use archive_proc::Archive;
use archive_proc::cli::ServeArgs;
use archive_proc::cluster::OfflineInputs;
use archive_proc::cluster_view::ClusterView;
use dynamics::AdaptationSystem;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 4,
        "usage: update_phases DB OFFLINE SYSTEM.sys [ROWS]"
    );
    let db = Path::new(&args[1]);
    let config = ServeArgs {
        offline: Some(args[2].clone().into()),
        ..ServeArgs::storing(db.to_path_buf(), "update-phases")
    }
    .recluster()
    .expect("--offline given");
    let archive = Archive::open_existing(db)?;
    let inputs = OfflineInputs::load(&config.offline)?;
    let previous: AdaptationSystem = dynamics::artifact::load(&args[3])?;
    let started = Instant::now();
    let mut view = ClusterView::new(&inputs, config.representation, args.get(4).map(Path::new))?;
    let opened = started.elapsed().as_secs_f64();
    let refreshed = view.refresh(&archive, &inputs, config.threads)?;
    println!(
        "{} thread(s); open rows {opened:.2} s; refresh {:.2} s: {} episodes, {} rows computed, {} reused",
        config.threads,
        refreshed.seconds,
        refreshed.episodes,
        refreshed.rows_computed,
        refreshed.rows_reused
    );
    let mut options = config.options(Some(previous));
    for pass in ["cold", "warm"] {
        let started = Instant::now();
        let outcome = view.cluster(&inputs, &options)?;
        println!(
            "{pass}: sweeps {:.2} s, refits {:.2} s, total {:.2} s, {} clusters",
            outcome.sweep_seconds,
            outcome.refit_seconds,
            started.elapsed().as_secs_f64(),
            outcome.system.clusters.len()
        );
        options.from = Some(outcome.system);
    }
    Ok(())
}
