//! The live pipeline: the real binaries over iceoryx2 give the same episodes
//! as the in-process experiment with the same seed.
//!
//! The process binaries must sit beside `colearn` (`cargo test --workspace`
//! builds them all; so does `cargo build`).

use std::path::PathBuf;
use std::process::Command;

use sim_proc::map_elites::{self, MapElitesConfig, Preset, RunOptions};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("colearn-live-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn binaries_present() -> PathBuf {
    let colearn = PathBuf::from(env!("CARGO_BIN_EXE_colearn"));
    let dir = colearn.parent().unwrap().to_path_buf();
    for bin in ["sim-proc", "learner-proc", "planner-proc"] {
        assert!(
            dir.join(bin).exists(),
            "{bin} is not built beside colearn in {}: run the workspace's tests (cargo test --workspace) or cargo build",
            dir.display()
        );
    }
    dir
}

#[test]
fn a_live_run_gives_the_same_episodes_as_the_in_process_run() {
    binaries_present();
    let dir = temp_dir("same");
    let repertoire = dir.join("tiny.rep");
    let config = MapElitesConfig {
        initial_population: 48,
        iterations: 0,
        ..MapElitesConfig::preset(Preset::Quick, 5)
    };
    map_elites::run(&config, &RunOptions::default(), |_| {})
        .unwrap()
        .repertoire
        .save(&repertoire)
        .unwrap();

    let args = |cmd: &str, out: &str| {
        vec![
            cmd.to_string(),
            "--repertoire".into(),
            repertoire.display().to_string(),
            "--env".into(),
            "leg2".into(),
            "--friction".into(),
            "0.9".into(),
            "--model".into(),
            "rte".into(),
            "--starts".into(),
            "2".into(),
            "--max-steps".into(),
            "12".into(),
            "--seed".into(),
            "4".into(),
            "--out".into(),
            dir.join(out).display().to_string(),
        ]
    };
    // The live run loses the learner and then the planner to SIGKILL, and
    // swaps the learner, mid-episode: the restarted and swapped processes
    // catch up from the services' history and the run is the same.
    let faults = [
        "--kill",
        "learner@4",
        "--kill",
        "planner@7",
        "--swap",
        "learner@10",
    ];
    for (cmd, out, extra) in [
        ("maze", "in-process", &[][..]),
        ("run", "live", &[][..]),
        ("run", "live-faults", &faults[..]),
    ] {
        let result = Command::new(env!("CARGO_BIN_EXE_colearn"))
            .args(args(cmd, out))
            .args(extra)
            .output()
            .unwrap();
        assert!(
            result.status.success(),
            "colearn {cmd} failed: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        if !extra.is_empty() {
            let stdout = String::from_utf8_lossy(&result.stdout);
            for event in [
                "restarted the learner",
                "restarted the planner",
                "swapped the learner",
            ] {
                assert!(stdout.contains(event), "no {event:?} in {stdout}");
            }
        }
    }
    for file in ["steps.csv", "episodes.csv", "summary.csv"] {
        let a = std::fs::read_to_string(dir.join("in-process").join(file)).unwrap();
        let b = std::fs::read_to_string(dir.join("live").join(file)).unwrap();
        assert_eq!(
            a, b,
            "{file} differs between the in-process and the live run"
        );
        assert!(a.lines().count() > 1);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
