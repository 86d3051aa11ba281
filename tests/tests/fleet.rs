//! `colearn fleet`: two robots and one archive in one namespace. Every
//! episode is stored exactly once, the archive re-clusters while they run,
//! and a learner takes the newer adaptation system between episodes.

use std::collections::HashMap;
use std::process::Command;

use tests::offline_fixtures::{tiny_offline, two_environments_stored};

#[test]
fn two_robots_share_one_archive_that_reclusters_while_they_run() {
    let dir = tests::temp_dir("fleet");
    let paths = tiny_offline(&dir);
    // Other robots' experience: the tiny offline directory's two
    // environments, stored as colearn table1 would.
    let (archive, seeded) = two_environments_stored(&paths, &dir.join("seed.db"));
    drop(archive);
    let out = dir.join("fleet");
    let result = Command::new(tests::binary("colearn"))
        .args(["fleet", "--offline"])
        .arg(&dir)
        .arg("--archive")
        .arg(dir.join("seed.db"))
        .args(["--robots", "2", "--episodes", "3", "--envs", "env2,env3"])
        .args([
            "--share",
            "on",
            "--max-steps",
            "8",
            "--recluster-every",
            "4",
        ])
        .args(["--seed", "5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "colearn fleet failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );

    // Every episode stored once: the seed's and three of each robot's.
    let db = archive_proc::Archive::open_existing(out.join("share-on/archive.db")).unwrap();
    let episodes = db.episodes().unwrap();
    assert_eq!(
        episodes.len(),
        seeded.len() + 6,
        "{} episodes",
        episodes.len()
    );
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
        assert_eq!(f.len(), 7, "{line}");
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
fn a_fleet_archive_killed_mid_run_loses_nothing() {
    let dir = tests::temp_dir("fleet-kill");
    let paths = tiny_offline(&dir);
    let (archive, seeded) = two_environments_stored(&paths, &dir.join("seed.db"));
    drop(archive);
    let out = dir.join("fleet");
    let result = Command::new(tests::binary("colearn"))
        .args(["fleet", "--offline"])
        .arg(&dir)
        .arg("--archive")
        .arg(dir.join("seed.db"))
        .args(["--robots", "2", "--episodes", "3", "--envs", "env2,env4"])
        .args(["--share", "on", "--max-steps", "8", "--seed", "6"])
        .args(["--kill-archive-after", "1", "--archive-down", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "colearn fleet failed: {stderr}");
    assert!(stderr.contains("restarting it"), "no restart: {stderr}");
    // Episodes finished while the archive was down waited in their
    // robots' spools: all are stored, each once.
    let db = archive_proc::Archive::open_existing(out.join("share-on/archive.db")).unwrap();
    // (The store is keyed by episode id, so a resent one counts once.)
    assert_eq!(db.episodes().unwrap().len(), seeded.len() + 6, "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}
