//! The live pipeline: the real binaries over iceoryx2 give the same episodes
//! as the in-process experiment with the same seed, through process kills,
//! an archive outage and swaps, and the archive ends with every episode
//! exactly once.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use archive_proc::Archive;
use tests::temp_dir;

/// [`tests::tiny_repertoire`], saved in `dir`.
fn tiny_repertoire(dir: &Path) -> PathBuf {
    let repertoire = dir.join("tiny.rep");
    tests::tiny_repertoire().save(&repertoire).unwrap();
    repertoire
}

/// `colearn CMD` over `repertoire` with the episode options every run of a
/// test shares, writing to `dir/out`.
fn colearn(cmd: &str, repertoire: &Path, episode_args: &[&str], out: &Path) -> Command {
    let mut c = Command::new(tests::binary("colearn"));
    c.arg(cmd)
        .arg("--repertoire")
        .arg(repertoire)
        .args(["--model", "rte"])
        .args(episode_args)
        .arg("--out")
        .arg(out);
    if cmd == "run" {
        // One namespace per run: tests run in parallel.
        let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
        c.args([
            "--namespace",
            &format!("{}-{}", name(out.parent().unwrap()), name(out)),
        ]);
    }
    c
}

fn check(cmd: &str, result: &Output) -> String {
    assert!(
        result.status.success(),
        "colearn {cmd} failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    String::from_utf8_lossy(&result.stdout).into_owned()
}

fn assert_same_episodes(a: &Path, b: &Path) {
    for file in ["steps.csv", "episodes.csv", "summary.csv"] {
        let x = std::fs::read_to_string(a.join(file)).unwrap();
        let y = std::fs::read_to_string(b.join(file)).unwrap();
        assert_eq!(
            x,
            y,
            "{file} differs between {} and {}",
            a.display(),
            b.display()
        );
        assert!(x.lines().count() > 1);
    }
}

/// The archive in `out` holds `starts` episodes of robot 1, numbered 0.. of
/// one session: each episode of the run, exactly once.
fn assert_archive_holds_each_episode_once(out: &Path, starts: u64) {
    let archive = Archive::open_existing(out.join("archive.db")).unwrap();
    let episodes = archive.episodes().unwrap();
    let mut sequences: Vec<u64> = episodes.iter().map(|e| e.id.sequence()).collect();
    sequences.sort_unstable();
    assert_eq!(sequences, (0..starts).collect::<Vec<_>>(), "{episodes:?}");
    assert!(episodes.iter().all(|e| e.robot == 1));
    assert!(
        episodes
            .iter()
            .all(|e| e.id.session() == episodes[0].id.session())
    );
    // Nothing is left waiting on the robot.
    let spool: Vec<_> = std::fs::read_dir(out.join("spool")).unwrap().collect();
    assert!(spool.is_empty(), "{spool:?}");
}

#[test]
fn a_live_run_gives_the_in_process_episodes_through_kills_an_outage_and_swaps() {
    let dir = temp_dir("same");
    let repertoire = tiny_repertoire(&dir);
    let episode_args = [
        "--env",
        "leg2",
        "--friction",
        "0.9",
        "--starts",
        "2",
        "--max-steps",
        "12",
        "--seed",
        "4",
    ];
    // The live run loses the learner, the planner and the simulator to
    // SIGKILL, and swaps the learner and then the planner, mid-episode: the
    // restarted and swapped processes catch up from the services' history
    // (the simulator from its journal) and the run is the same. The archive is killed at the first state and kept down for
    // 5 s, so the first episode's upload finds no archive and is resent. It
    // runs with the processes polling for their messages (the plain live run
    // is woken by events), which must not change a step either.
    let faults = [
        "--cpus",
        "poll",
        "--kill",
        "learner@4",
        "--kill",
        "planner@7",
        "--kill",
        "sim@12",
        "--swap",
        "learner@10",
        "--swap",
        "planner@14",
        "--kill",
        "archive@1+5",
    ];
    let out = |name: &str| dir.join(name);
    check(
        "maze",
        &colearn("maze", &repertoire, &episode_args, &out("in-process"))
            .output()
            .unwrap(),
    );
    check(
        "run",
        &colearn("run", &repertoire, &episode_args, &out("live"))
            .output()
            .unwrap(),
    );
    let stdout = check(
        "run",
        &colearn("run", &repertoire, &episode_args, &out("live-faults"))
            .args(faults)
            .output()
            .unwrap(),
    );
    for event in [
        "restarted the learner",
        "restarted the planner",
        "restarted the archive",
        "restarted the simulator",
        "swapped the learner",
        "swapped the planner",
    ] {
        assert!(stdout.contains(event), "no {event:?} in {stdout}");
    }
    assert_same_episodes(&out("in-process"), &out("live"));
    assert_same_episodes(&out("in-process"), &out("live-faults"));
    assert_archive_holds_each_episode_once(&out("live"), 2);
    assert_archive_holds_each_episode_once(&out("live-faults"), 2);
    // The first upload was sent while the archive was down, and again after.
    let uploads = std::fs::read_to_string(out("live-faults").join("uploads.csv")).unwrap();
    let resent = uploads
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2).and_then(|a| a.parse::<u32>().ok()) > Some(1))
        .count();
    assert!(resent >= 1, "no upload needed a resend:\n{uploads}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn colearn_swap_replaces_the_processes_of_a_running_pipeline_without_missing_a_step() {
    let dir = temp_dir("swap");
    let repertoire = tiny_repertoire(&dir);
    let episode_args = [
        "--env",
        "leg1",
        "--starts",
        "3",
        "--max-steps",
        "25",
        "--seed",
        "2",
    ];
    let live = dir.join("live");
    let mut run = colearn("run", &repertoire, &episode_args, &live);
    let namespace = run
        .get_args()
        .skip_while(|a| *a != "--namespace")
        .nth(1)
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let run = run
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let swap = |role: &str| {
        Command::new(tests::binary("colearn"))
            .args(["swap", role, "--namespace", &namespace, "--timeout", "60"])
            .output()
            .unwrap()
    };
    // Until the pipeline is up, `colearn swap` says no pipeline is running.
    let start = Instant::now();
    let first = loop {
        let out = swap("learner");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        if out.status.success() || !err.contains("no pipeline is running") {
            break out;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{err}");
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = check("swap learner", &first);
    assert!(text.contains("swapped the learner"), "{text}");
    let text = check("swap planner", &swap("planner"));
    assert!(text.contains("swapped the planner"), "{text}");
    // The archive is not swapped (a kill loses nothing): refused, and the
    // run goes on.
    let refused = swap("archive");
    assert!(!refused.status.success());

    let result = run.wait_with_output().unwrap();
    check("run", &result);
    check(
        "maze",
        &colearn("maze", &repertoire, &episode_args, &dir.join("in-process"))
            .output()
            .unwrap(),
    );
    assert_same_episodes(&dir.join("in-process"), &live);
    assert_archive_holds_each_episode_once(&live, 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_step_budget_beyond_the_replay_history_is_refused_before_anything_starts() {
    let dir = temp_dir("budget");
    let repertoire = tiny_repertoire(&dir);
    let out = colearn(
        "run",
        &repertoire,
        &["--max-steps", "500"],
        &dir.join("live"),
    )
    .output()
    .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--max-steps 500"), "{err}");
    assert!(
        !dir.join("live").join("sim.log").exists(),
        "no process started"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
