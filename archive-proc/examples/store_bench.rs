//! Store throughput of the archive: episodes of 20 interactions per second,
//! each stored in its own transaction as an upload would be, with durable
//! (`synchronous = FULL`) and process-crash-safe (`NORMAL`) commits; then read
//! and export rates. Prints medians over rounds.
//!
//! `cargo run --release -p archive-proc --example store_bench [-- DIR]`
//! (DIR: where the database goes; the temp directory by default).

use archive_proc::{Archive, ArchiveOptions, Durability};
use dynamics::stats::median;
use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
use std::time::Instant;

const INTERACTIONS: usize = 20;
const EPISODES_PER_ROUND: u64 = 200;
const ROUNDS: usize = 7;

fn episode(sequence: u64) -> Episode {
    let robot = (sequence % 4) as u32;
    Episode {
        id: EpisodeId::new(robot, 0, sequence),
        robot,
        repertoire: RepertoireId(1),
        recorded_at_ms: 1_700_000_000_000 + sequence,
        interactions: (0..INTERACTIONS)
            .map(|i| {
                let t = sequence as f64 * 0.01 + i as f64 * 0.1;
                EpisodeInteraction {
                    gait: ((sequence as usize * 7 + i * 13) % 753) as u32,
                    displacement: [t.sin(), t.cos()],
                    yaw_change: t.sin() * 0.5,
                    arc: ArcParams::new(0.2, t.cos() * 0.1, t.sin()),
                    collided: i.is_multiple_of(7),
                }
            })
            .collect(),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args_os()
        .nth(1)
        .map_or_else(std::env::temp_dir, Into::into);
    println!(
        "store_bench: {ROUNDS} rounds of {EPISODES_PER_ROUND} episodes x {INTERACTIONS} interactions, one transaction each, in {}",
        dir.display()
    );
    for durability in [Durability::Full, Durability::Normal] {
        let path = dir.join(format!(
            "colearn-store-bench-{}-{durability:?}.db",
            std::process::id()
        ));
        let cleanup = || {
            for suffix in ["", "-wal", "-shm"] {
                let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
            }
        };
        cleanup();
        let options = ArchiveOptions {
            durability,
            ..ArchiveOptions::default()
        };
        let mut archive = Archive::open_with(&path, options)?;
        let mut store_rates = Vec::new();
        let mut latencies_us = Vec::new();
        let mut next = 0u64;
        for _ in 0..ROUNDS {
            let episodes: Vec<Episode> = (next..next + EPISODES_PER_ROUND).map(episode).collect();
            next += EPISODES_PER_ROUND;
            let start = Instant::now();
            for e in &episodes {
                let t = Instant::now();
                archive.store(e)?;
                latencies_us.push(t.elapsed().as_secs_f64() * 1e6);
            }
            store_rates.push(EPISODES_PER_ROUND as f64 / start.elapsed().as_secs_f64());
        }
        // Retried uploads (AlreadyStored) cost a read, no write.
        let start = Instant::now();
        for s in 0..EPISODES_PER_ROUND {
            archive.store(&episode(s))?;
        }
        let retry_rate = EPISODES_PER_ROUND as f64 / start.elapsed().as_secs_f64();
        let mut read_rates = Vec::new();
        let mut export_rates = Vec::new();
        for _ in 0..ROUNDS {
            let start = Instant::now();
            let all = archive.episodes()?;
            read_rates.push(all.len() as f64 / start.elapsed().as_secs_f64());
            let start = Instant::now();
            let rows = archive.export_csv(std::io::sink())?;
            export_rates.push(rows as f64 / start.elapsed().as_secs_f64());
        }
        drop(archive);
        let start = Instant::now();
        let reopened = Archive::open_with(&path, options)?;
        let open_ms = start.elapsed().as_secs_f64() * 1e3;
        let size = std::fs::metadata(&path).map_or(0, |m| m.len());
        println!(
            "{durability:?}: store median {:.0} episodes/s (median {:.0} us, p90 {:.0} us per store); \
             retried store {retry_rate:.0}/s; episodes() {:.0} episodes/s; export {:.0} rows/s; \
             reopen with quick_check {open_ms:.1} ms at {} episodes, {:.1} MB",
            median(&store_rates).expect("ROUNDS > 0"),
            median(&latencies_us).expect("ROUNDS > 0"),
            {
                let mut l = latencies_us;
                l.sort_by(f64::total_cmp);
                l[l.len() * 9 / 10]
            },
            median(&read_rates).expect("ROUNDS > 0"),
            median(&export_rates).expect("ROUNDS > 0"),
            reopened.count()?,
            size as f64 / 1e6
        );
        drop(reopened);
        cleanup();
    }
    Ok(())
}
