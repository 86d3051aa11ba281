//! A scenario's labelled archive (`colearn table1`): its environments'
//! episodes, each interaction a random gait of the kept repertoire, stored
//! through the store robots upload to, each labelled with its true
//! environment (for evaluation only).

use std::path::Path;

use anyhow::{Context, Result};
use dynamics::Repertoire;

/// `colearn table1`: the labelled episodes of `scenario`'s environments
/// (Table I's, Sec. V-D, by default) over the kept repertoire of the
/// offline directory `dir`, stored in the archive `db` (created or added
/// to; storing is idempotent by episode id, so a rerun with the same seed
/// adds nothing). Returns the summary line.
pub fn build(
    dir: &Path,
    db: &Path,
    scenario: &dynamics::Scenario,
    seed: u64,
    threads: usize,
) -> Result<String> {
    let paths = dynamics::OfflinePaths::in_dir(dir);
    let kept = Repertoire::load(&paths.kept).with_context(|| {
        format!(
            "the kept repertoire of {} (run `colearn offline --out {}` first)",
            dir.display(),
            dir.display()
        )
    })?;
    let envs = &scenario.environments;
    let total = scenario.episodes();
    progress::line(&format!(
        "table1: {total} episodes from {} environments of {} ({})",
        envs.len(),
        crate::adaptation_cli::title_of(scenario),
        scenario.names()
    ));
    // 13 interactions per episode on average when uniform on 6..20.
    let interactions: usize = envs
        .iter()
        .map(|e| e.episodes * e.length.unwrap_or(13))
        .sum();
    let bar = offline::chain::bar("table1", interactions as u64);
    let episodes =
        offline::table1::generate(&kept, envs, seed, threads, &|d| bar.set_position(d as u64))?;
    bar.finish();
    let mut archive = archive_proc::Archive::open(db)?;
    archive.bind_repertoire(dynamics::RepertoireId::of(&kept), kept.len() as u32)?;
    let stored = crate::adaptation_cli::store_labelled(&mut archive, &episodes)?;
    let interactions: usize = episodes.iter().map(|e| e.episode.interactions.len()).sum();
    Ok(format!(
        "table1: {} episodes ({stored} new), {interactions} interactions -> {}",
        episodes.len(),
        db.display()
    ))
}
