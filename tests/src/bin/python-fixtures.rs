//! The artifacts the Python package's tests (python/tests) run on, made in
//! seconds in the directory given as the one argument: a tiny offline
//! directory (`DIR/offline`, as `colearn offline` lays it out) and an
//! archive of two Table I environments' episodes over it (`DIR/table.db`,
//! labelled, as `colearn table1` stores them). Prints the two paths.

use tests::offline_fixtures::{tiny_offline, two_environments_stored};

fn main() -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(
        std::env::args_os()
            .nth(1)
            .ok_or_else(|| anyhow::anyhow!("usage: python-fixtures DIR"))?,
    );
    let offline = dir.join("offline");
    std::fs::create_dir_all(&offline)?;
    let paths = tiny_offline(&offline);
    let db = dir.join("table.db");
    let (mut archive, episodes) = two_environments_stored(&paths, &db);
    for e in &episodes {
        archive.set_label(e.episode.id, &e.label, &e.environment)?;
    }
    drop(archive);
    println!("offline {}", offline.display());
    println!("archive {} ({} episodes)", db.display(), episodes.len());
    Ok(())
}
