//! The archive writer that `tests/archive_crash.rs` kills: it stores
//! deterministic episodes of `ROBOTS` robots into the archive at the path
//! given as its one argument, in a loop, and prints `STORED <id> <outcome>`
//! after each store() returns (the robot's answer).

use std::io::Write;

use archive_proc::Archive;
use tests::archive_fixtures::episode;

/// Robots whose episodes it interleaves.
const ROBOTS: u32 = 3;
/// Bounded, so a writer whose test died ends by itself.
const MAX_EPISODES: u64 = 100_000;

fn main() -> anyhow::Result<()> {
    let path = std::env::args_os()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: archive-crash-writer DB"))?;
    let mut archive = Archive::open(&path)?;
    let mut out = std::io::stdout().lock();
    for i in 0..MAX_EPISODES {
        let e = episode((i % u64::from(ROBOTS)) as u32, i, 20);
        // A restarted writer meets the episodes its predecessor stored
        // again (robots retry): either outcome answers the robot.
        let outcome = archive.store(&e)?;
        writeln!(out, "STORED {} {outcome:?}", e.id)?;
        out.flush()?;
    }
    Ok(())
}
