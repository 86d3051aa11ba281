//! MAP-Elites: deterministic whatever the thread count, and a killed run
//! resumed from its checkpoint ends as an uninterrupted one.

use std::path::PathBuf;

use dynamics::Repertoire;
use map_elites::{self, MapElitesCheckpoint, MapElitesConfig, Preset, RunOptions};

/// A small run: 24 initial gaits, 4 iterations of 16 offspring.
fn small() -> MapElitesConfig {
    MapElitesConfig {
        initial_population: 24,
        iterations: 4,
        offspring: 16,
        ..MapElitesConfig::preset(Preset::Quick, 11)
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("colearn-me-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(config: &MapElitesConfig, options: &RunOptions) -> map_elites::MapElitesOutcome {
    map_elites::run(config, options, |_| {}).unwrap()
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let config = small();
    let one = run(
        &config,
        &RunOptions {
            threads: 1,
            ..RunOptions::default()
        },
    );
    let three = run(
        &config,
        &RunOptions {
            threads: 3,
            ..RunOptions::default()
        },
    );
    assert!(one.complete && three.complete);
    assert!(
        one.repertoire.len() > 10,
        "only {} gaits",
        one.repertoire.len()
    );
    assert_eq!(one.repertoire, three.repertoire);
    assert_eq!(one.evaluations, (24 + 4 * 16) as u64);
    // Another seed gives another repertoire.
    let other = run(
        &MapElitesConfig { seed: 12, ..config },
        &RunOptions {
            threads: 2,
            ..RunOptions::default()
        },
    );
    assert_ne!(one.repertoire, other.repertoire);
}

#[test]
fn a_killed_run_resumes_to_the_same_repertoire() {
    let config = small();
    let dir = temp_dir("resume");
    let checkpoint = dir.join("run.checkpoint");
    let uninterrupted = run(
        &config,
        &RunOptions {
            threads: 2,
            ..RunOptions::default()
        },
    );

    // "Killed" after 3 iterations with a checkpoint every 2: iteration 3 is lost.
    let killed = run(
        &config,
        &RunOptions {
            threads: 2,
            checkpoint_every: 2,
            checkpoint: Some(checkpoint.clone()),
            stop_after: Some(3),
            ..RunOptions::default()
        },
    );
    assert!(!killed.complete);
    let saved = MapElitesCheckpoint::load(&checkpoint).unwrap();
    assert_eq!(saved.iterations_done, 2);

    let resumed = run(
        &config,
        &RunOptions {
            threads: 1,
            checkpoint_every: 2,
            checkpoint: Some(checkpoint.clone()),
            resume: true,
            ..RunOptions::default()
        },
    );
    assert!(resumed.complete);
    assert_eq!(resumed.iterations_done, 4);
    assert_eq!(resumed.evaluations, uninterrupted.evaluations);
    assert_eq!(resumed.repertoire, uninterrupted.repertoire);

    // The saved repertoire file round-trips; it has no deployment baselines
    // yet (the command line measures them after the run), so the models'
    // loader refuses it and names the command.
    let file = dir.join("run.rep");
    resumed.repertoire.save(&file).unwrap();
    assert_eq!(
        Repertoire::load_unmeasured(&file).unwrap(),
        uninterrupted.repertoire
    );
    let refused = Repertoire::load(&file).unwrap_err().to_string();
    assert!(refused.contains("colearn baseline"), "{refused}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_checkpoint_of_other_settings_is_refused() {
    let dir = temp_dir("mismatch");
    let checkpoint = dir.join("run.checkpoint");
    let config = MapElitesConfig {
        iterations: 1,
        ..small()
    };
    run(
        &config,
        &RunOptions {
            checkpoint_every: 1,
            checkpoint: Some(checkpoint.clone()),
            ..RunOptions::default()
        },
    );
    let other_seed = MapElitesConfig { seed: 99, ..config };
    let err = map_elites::run(
        &other_seed,
        &RunOptions {
            checkpoint: Some(checkpoint.clone()),
            resume: true,
            ..RunOptions::default()
        },
        |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("other settings"), "{err}");

    // A truncated checkpoint is a clear error naming the file, not a panic.
    let bytes = std::fs::read(&checkpoint).unwrap();
    std::fs::write(&checkpoint, &bytes[..bytes.len() / 2]).unwrap();
    let err = map_elites::run(
        &config,
        &RunOptions {
            checkpoint: Some(checkpoint.clone()),
            resume: true,
            ..RunOptions::default()
        },
        |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("run.checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
