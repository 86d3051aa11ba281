//! `colearn fleet`: two robots and one archive in one namespace. Every
//! episode is stored exactly once, the archive re-clusters while they run,
//! a learner takes the newer adaptation system between episodes, an archive
//! killed mid-run loses nothing and clusters again after its restart, a
//! robot's killed process is restarted without disturbing the other robot,
//! an archive of another repertoire is refused, and robots on hosts of
//! their own (network namespaces) lose nothing when their links are cut.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

use tests::offline_fixtures::{tiny_offline, two_environments_stored};

/// Runs `colearn fleet` (sharing on, two robots of three 8-step episodes)
/// over the tiny offline directory in `name`'s folder, its archive seeded
/// with two environments' episodes (other robots' experience, stored as
/// `colearn table1` would), with `extra` options. Returns the folder, the
/// fleet's output folder, how many episodes the seed held, and the stderr.
fn fleet(name: &str, extra: &[&str]) -> (PathBuf, PathBuf, usize, String) {
    let dir = tests::temp_dir(name);
    let paths = tiny_offline(&dir);
    let (archive, seeded) = two_environments_stored(&paths, &dir.join("seed.db"));
    drop(archive);
    let (out, result) = run_fleet(&dir, extra);
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    assert!(result.status.success(), "colearn fleet failed: {stderr}");
    (dir, out, seeded.len(), stderr)
}

/// `colearn fleet` over the offline directory `dir` and its `seed.db`, as
/// [`fleet`] describes; returns its output folder and how it ended.
fn run_fleet(dir: &std::path::Path, extra: &[&str]) -> (PathBuf, std::process::Output) {
    let out = dir.join("fleet");
    let result = Command::new(tests::binary("colearn"))
        .args(["fleet", "--offline"])
        .arg(dir)
        .arg("--archive")
        .arg(dir.join("seed.db"))
        .args(["--robots", "2", "--episodes", "3", "--share", "on"])
        .args(if extra.contains(&"--max-steps") {
            &[][..]
        } else {
            &["--max-steps", "8"][..]
        })
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (out, result)
}

/// The fleet's archive in `out` holds the `seeded` episodes and the three
/// of each of robots 201 and 202, each once (the store is keyed by id).
fn assert_both_robots_stored_once(out: &std::path::Path, seeded: usize, stderr: &str) {
    let db = archive_proc::Archive::open_existing(out.join("share-on/archive.db")).unwrap();
    let episodes = db.episodes().unwrap();
    assert_eq!(episodes.len(), seeded + 6, "{stderr}");
    for robot in [201, 202] {
        assert_eq!(
            episodes.iter().filter(|e| e.id.robot() == robot).count(),
            3,
            "robot {robot}: {stderr}"
        );
    }
}

#[test]
fn two_robots_share_one_archive_that_reclusters_while_they_run() {
    // The clustering at normal priority: under a parallel test suite a
    // niced one may wait past the run's end, and this test is about the
    // mechanism (a new version published and taken), not the priority.
    // Re-clustering after the robots' first episodes (2 uploads) leaves two
    // episodes' time for a version to be published and taken: after 4 it was
    // a race with the robots' last episode, lost now and then since the
    // simulator got faster (issue 25).
    let (dir, out, seeded, _) = fleet(
        "fleet",
        &[
            "--envs",
            "env2,env3",
            "--recluster-every",
            "2",
            "--seed",
            "5",
            "--clustering-nice",
            "0",
        ],
    );
    // Every episode stored once: the seed's and three of each robot's.
    let db = archive_proc::Archive::open_existing(out.join("share-on/archive.db")).unwrap();
    let episodes = db.episodes().unwrap();
    assert_eq!(episodes.len(), seeded + 6, "{} episodes", episodes.len());
    let mut per_robot: HashMap<u32, usize> = HashMap::new();
    for e in &episodes {
        *per_robot.entry(e.id.robot()).or_default() += 1;
    }

    // The versions behind each robot's episodes: the seed's clustering
    // from the first, and a newer one taken between two episodes.
    let csv = std::fs::read_to_string(out.join("fleet.csv")).unwrap();
    let mut versions: HashMap<String, Vec<u64>> = HashMap::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 8, "{line}");
        let version = f[6]
            .parse()
            .unwrap_or_else(|_| panic!("no version: {line}"));
        versions.entry(f[1].to_string()).or_default().push(version);
    }
    assert_eq!(versions.len(), 2, "{csv}");
    for robot in versions.keys() {
        let id: u32 = robot.parse().unwrap();
        assert_eq!(per_robot.get(&id), Some(&3), "robot {id}: {per_robot:?}");
    }
    for v in versions.values() {
        assert_eq!(v.len(), 3, "{csv}");
        assert_eq!(v[0], 1, "the first episode uses the seed's system: {csv}");
        assert!(v.windows(2).all(|w| w[0] <= w[1]), "{csv}");
    }
    assert!(
        versions.values().any(|v| v[2] > v[0]),
        "no learner took a newer system between episodes: {csv}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_fleet_archive_killed_mid_run_loses_nothing_and_clusters_again() {
    // SIGKILL 1.5 s after the robots start (while they run their first
    // episodes: 30-step episodes, so that the run lasts past the kill on an
    // idle machine too), down for 2 s, then restarted by the fleet; a
    // clustering due every 4 interactions, at normal priority (see the test
    // above).
    // Not sooner: an archive still starting under a loaded machine can be
    // killed while it creates an iceoryx2 service, which iceoryx2 0.10 then
    // reports as hanging in creation to every later process for good
    // (iceoryx2 issue 1584); the fleet gives such an archive up after its
    // restart limit, and this test is about a kill mid-run.
    let (dir, out, seeded, stderr) = fleet(
        "fleet-kill",
        &[
            "--envs",
            "env2,env4",
            "--seed",
            "6",
            "--kill-archive-after",
            "1.5",
            "--max-steps",
            "30",
            "--archive-down",
            "2",
            "--recluster-every",
            "4",
            "--clustering-nice",
            "0",
        ],
    );
    assert!(stderr.contains("restarting it"), "no restart: {stderr}");
    // Episodes finished while the archive was down waited in their
    // robots' spools: all are stored, each once (the store is keyed by
    // episode id, so a resent one counts once).
    let db = archive_proc::Archive::open_existing(out.join("share-on/archive.db")).unwrap();
    assert_eq!(db.episodes().unwrap().len(), seeded + 6, "{stderr}");
    // The restarted archive took up the clustering: it republished the
    // latest system, then made a new one of what it stored since.
    let log = std::fs::read_to_string(out.join("share-on/archive.log")).unwrap();
    let restarted = log
        .rfind("republishing the latest adaptation system")
        .unwrap_or_else(|| panic!("the restarted archive republished nothing: {log}"));
    assert!(
        log[restarted..].contains("adaptation system made"),
        "no clustering after the restart: {log}"
    );
    // And by the end its newest system covers the robots' episodes.
    let report = std::fs::read_to_string(out.join("fleet.md")).unwrap();
    let line = report
        .lines()
        .find(|l| l.contains("newest adaptation system"))
        .unwrap_or_else(|| panic!("no archive line: {report}"));
    assert!(
        line.contains(&format!("({} episodes", seeded + 6)) && !line.contains("still due"),
        "{line}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_whose_process_is_killed_goes_on_and_the_other_is_unaffected() {
    let (dir, out, seeded, stderr) = fleet(
        "fleet-kill-robot",
        &[
            "--envs",
            "env2,env3",
            "--seed",
            "7",
            "--kill-robot-process",
            "sim@5",
        ],
    );
    let report = std::fs::read_to_string(out.join("fleet.md")).unwrap();
    let restarts: Vec<&str> = report
        .lines()
        .filter(|l| l.contains("was restarted"))
        .collect();
    assert_eq!(restarts.len(), 1, "{report}\n{stderr}");
    assert!(
        restarts[0].contains("robot 201") && restarts[0].contains("the simulator"),
        "{}",
        restarts[0]
    );
    // Both robots ran all their episodes, each stored once.
    assert_both_robots_stored_once(&out, seeded, &stderr);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_seed_archive_of_another_repertoire_or_with_no_episode_is_refused_before_any_robot_starts() {
    let dir = tests::temp_dir("fleet-foreign");
    tiny_offline(&dir);
    // The seed archive holds episodes of the archive tests' repertoire, not
    // of the offline directory's kept one.
    let mut foreign = archive_proc::Archive::open(dir.join("seed.db")).unwrap();
    foreign
        .store(&tests::archive_fixtures::episode(7, 0, 5))
        .unwrap();
    drop(foreign);
    let (out, result) = run_fleet(&dir, &[]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "accepted: {stderr}");
    assert!(
        stderr.contains("holds repertoire") && stderr.contains("the robots run repertoire"),
        "{stderr}"
    );
    assert!(
        !out.join("share-on/robot-201").exists(),
        "a robot started: {stderr}"
    );

    // An archive without an episode: its archive would never cluster it.
    for file in ["seed.db", "seed.db-wal", "seed.db-shm"] {
        let _ = std::fs::remove_file(dir.join(file));
    }
    drop(archive_proc::Archive::open(dir.join("seed.db")).unwrap());
    let (out, result) = run_fleet(&dir, &[]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "accepted: {stderr}");
    assert!(
        stderr.contains("holds no episode the clustering can use"),
        "{stderr}"
    );
    assert!(
        !out.join("share-on/robot-201").exists(),
        "a robot started: {stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Whether this machine lets a test make network namespaces (root with
/// the capabilities, iproute2), as `colearn fleet --hosts netns` needs:
/// the fleet's own probe, a namespace made and removed.
fn can_make_hosts() -> bool {
    let probe = format!("colearn-test-probe-{}", std::process::id());
    let ip = |args: &[&str]| {
        Command::new("ip")
            .args(args)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    ip(&["netns", "add", &probe]) && ip(&["netns", "del", &probe])
}

#[test]
fn robots_on_hosts_of_their_own_lose_nothing_when_their_links_are_cut() {
    let extra = [
        "--transport",
        "zenoh",
        "--hosts",
        "netns",
        "--envs",
        "env2,env3",
        "--seed",
        "8",
        "--max-steps",
        "30",
    ];
    if !can_make_hosts() {
        // Where the machine does not allow it, the fleet says so and stops.
        let dir = tests::temp_dir("fleet-netns-refused");
        let paths = tiny_offline(&dir);
        drop(two_environments_stored(&paths, &dir.join("seed.db")).0);
        let (out, result) = run_fleet(&dir, &extra);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "accepted: {stderr}");
        assert!(
            stderr.contains("needs root") || stderr.contains("could not make a network namespace"),
            "{stderr}"
        );
        assert!(!out.join("share-on/robot-201").exists(), "{stderr}");
        eprintln!("no root or no iproute2 here: checked the refusal only");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    // Each robot's link cut soon after the start, for longer than the
    // lease (3 s), one by `ip link set down`, the other by a silent loss
    // (netem, or blackhole routes where the kernel has no netem).
    let mut args = extra.to_vec();
    args.extend(["--link-faults", "0.5,1", "--link-down", "4"]);
    let (dir, out, seeded, stderr) = fleet("fleet-netns", &args);
    assert!(stderr.contains("2 link faults injected"), "{stderr}");
    // Every episode stored, each once.
    assert_both_robots_stored_once(&out, seeded, &stderr);
    for robot in [201, 202] {
        // Its processes ran in its namespace: its uplink reached the
        // archive at the archive's end of its own link, not on loopback.
        let log =
            std::fs::read_to_string(out.join(format!("share-on/uplink-{robot}.log"))).unwrap();
        assert!(
            log.contains("connecting to the archive") && log.contains("tls/10."),
            "{log}"
        );
    }
    // The cuts cut: an uplink saw the archive's token go, or an episode
    // needed more than one attempt.
    let affected = [201, 202].iter().any(|robot| {
        let log = std::fs::read_to_string(out.join(format!("share-on/uplink-{robot}.log")))
            .unwrap_or_default();
        log.contains("liveliness changed up=false")
            || log
                .lines()
                .filter(|l| l.contains("episode forwarded"))
                .any(|l| !l.contains("attempts=1 "))
    });
    assert!(affected, "no uplink noticed a cut link: {stderr}");
    // No namespace is left behind (this is the suite's only netns fleet).
    let left = Command::new("ip").args(["netns", "list"]).output().unwrap();
    let left = String::from_utf8_lossy(&left.stdout);
    assert!(!left.contains("-robot-"), "{left}");
    std::fs::remove_dir_all(&dir).unwrap();
}
