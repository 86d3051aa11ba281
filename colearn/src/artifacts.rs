//! Building the artifacts the experiments read: a repertoire by MAP-Elites
//! and Table I's labelled archive. One place for both, shared by
//! `colearn demo`, `colearn table1` and `colearn paper`.

use std::path::Path;

use anyhow::{Context, Result};
use dynamics::Repertoire;
use map_elites::{MapElitesConfig, Preset, RunOptions};

/// Builds the MAP-Elites repertoire of `preset` and `seed` at `path`, unless
/// one is there: a stopped run resumes from its checkpoint beside `path`.
/// Returns whether it built one. `who` prefixes the progress lines.
pub fn build_repertoire(path: &Path, preset: Preset, seed: u64, who: &str) -> Result<bool> {
    if path.exists() {
        return Ok(false);
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let config = MapElitesConfig::preset(preset, seed);
    eprintln!(
        "{who}: building a {preset:?} repertoire ({} + {} x {} evaluations of 4 s gaits; resumable)...",
        config.initial_population, config.iterations, config.offspring
    );
    let bar = progress::Progress::new("map-elites", "it", config.iterations as u64);
    let checkpoint = map_elites::default_checkpoint_path(path);
    let options = RunOptions {
        checkpoint: Some(checkpoint.clone()),
        resume: true,
        ..RunOptions::default()
    };
    let outcome = map_elites::run(&config, &options, |p| {
        bar.set_position(p.iteration as u64);
        bar.set_message(format!(
            "cells {} ({:.0} evals/s)",
            p.filled, p.evaluations_per_second
        ));
    })?;
    bar.finish();
    outcome.repertoire.save(path)?;
    // The repertoire is saved; its checkpoint is no longer needed.
    let _ = std::fs::remove_file(checkpoint);
    eprintln!(
        "{who}: {}",
        outcome
            .repertoire
            .summary()
            .to_string()
            .lines()
            .next()
            .unwrap_or("")
    );
    Ok(true)
}

/// `colearn table1`: the labelled episodes of `scenario`'s environments
/// (Table I's, Sec. V-D, by default) over the kept repertoire of the
/// offline directory `dir`, stored in the archive `db` (created or added
/// to; storing is idempotent by episode id, so a rerun with the same seed
/// adds nothing). Returns the summary line.
pub fn table1_archive(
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
        experiments::adaptation_cli::title_of(scenario),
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
    let stored = experiments::adaptation_cli::store_labelled(&mut archive, &episodes)?;
    let interactions: usize = episodes.iter().map(|e| e.episode.interactions.len()).sum();
    Ok(format!(
        "table1: {} episodes ({stored} new), {interactions} interactions -> {}",
        episodes.len(),
        db.display()
    ))
}
