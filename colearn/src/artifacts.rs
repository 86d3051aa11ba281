//! Building the repertoire the experiments read, by MAP-Elites, shared by
//! `colearn demo` and `colearn paper` (Table I's labelled archive is
//! `experiments::labelled_archive`).

use std::path::Path;

use anyhow::{Context, Result};
use map_elites::{MapElitesConfig, Preset, RunOptions};

/// Builds the MAP-Elites repertoire of `preset` and `seed` at `path`, unless
/// one is there and `keep_existing`: a stopped run resumes from its
/// checkpoint beside `path`, which is named by the robot's physics
/// fingerprint so that a run stopped on other physics is not resumed.
/// Returns whether it built one. `who` prefixes the progress lines.
pub fn build_repertoire(
    path: &Path,
    preset: Preset,
    seed: u64,
    who: &str,
    keep_existing: bool,
) -> Result<bool> {
    if path.exists() {
        if keep_existing {
            return Ok(false);
        }
        std::fs::remove_file(path)
            .with_context(|| format!("removing the stale {}", path.display()))?;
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
    let checkpoint = checkpoint_path(path);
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

/// `path`'s MAP-Elites checkpoint for the robot's physics:
/// `NAME.PHYSICS.checkpoint`.
fn checkpoint_path(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{:016x}.checkpoint", robot::PHYSICS_FINGERPRINT));
    path.with_file_name(name)
}
