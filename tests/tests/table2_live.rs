//! `colearn experiment table2 --live` runs every model through the real
//! process pipeline and gives the episodes of the in-process run, both
//! mixture learners' included (dpmm-arc learns from the arcs the
//! interaction messages carry).

use std::process::Command;

use tests::offline_fixtures::{tiny_offline, tiny_system, two_environments_stored};

#[test]
fn table2_live_gives_the_in_process_episodes() {
    let dir = tests::temp_dir("table2");
    let paths = tiny_offline(&dir);
    let (archive, _) = two_environments_stored(&paths, &dir.join("archive.db"));
    let system = dir.join("system-xy.sys");
    let arc_system = dir.join("system-arc.sys");
    let xy = tiny_system(&dir, &archive, dynamics::Representation::Displacement);
    dynamics::artifact::save(&xy, &system).unwrap();
    let arc = tiny_system(&dir, &archive, dynamics::Representation::Arc);
    dynamics::artifact::save(&arc, &arc_system).unwrap();
    let run = |name: &str, live: bool| {
        let out = dir.join(name);
        let mut c = Command::new(tests::binary("colearn"));
        c.args(["experiment", "table2", "--offline"])
            .arg(&dir)
            .arg("--system")
            .arg(&system)
            .arg("--system")
            .arg(&arc_system)
            .args(["--models", "dpmm-xy,dpmm-arc,rte", "--environments", "3"])
            .args(["--starts", "2", "--max-steps", "10", "--seed", "3"])
            .arg("--out")
            .arg(&out);
        if live {
            c.arg("--live");
        }
        let result = c.output().unwrap();
        assert!(
            result.status.success(),
            "table2 ({name}) failed: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        out
    };
    let (in_process, live) = (run("in-process", false), run("live", true));
    for file in ["env-3/steps.csv", "env-3/episodes.csv", "table2.md"] {
        let a = std::fs::read_to_string(in_process.join(file)).unwrap();
        let b = std::fs::read_to_string(live.join(file)).unwrap();
        assert_eq!(
            a, b,
            "{file} differs between the in-process and the live run"
        );
        assert!(a.lines().count() > 2, "{file}: {a}");
    }
    let steps = std::fs::read_to_string(in_process.join("env-3/steps.csv")).unwrap();
    for model in ["dpmm-xy,", "dpmm-arc,"] {
        assert!(steps.lines().any(|l| l.starts_with(model)), "{steps}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
