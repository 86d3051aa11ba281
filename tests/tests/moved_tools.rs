//! `sim-proc`'s tooling subcommands moved to `colearn` (issue 26); for one
//! release the old spellings are forwarded, with a warning, and give what
//! the new ones give.

use std::process::Command;

#[test]
fn an_old_sim_proc_tool_spelling_runs_the_colearn_tool_and_says_so() {
    let old = Command::new(tests::binary("sim-proc"))
        .args(["execute", "--hold", "--seed", "2"])
        .output()
        .unwrap();
    let new = Command::new(tests::binary("colearn"))
        .args(["execute", "--hold", "--seed", "2"])
        .output()
        .unwrap();
    assert!(old.status.success() && new.status.success());
    let stderr = String::from_utf8_lossy(&old.stderr);
    assert!(
        stderr.contains("sim-proc execute is now `colearn execute`"),
        "{stderr}"
    );
    assert!(String::from_utf8_lossy(&new.stdout).contains("lifespan"));
    assert_eq!(old.stdout, new.stdout);
}

#[test]
fn the_simulator_process_refuses_an_unknown_subcommand() {
    let out = Command::new(tests::binary("sim-proc"))
        .arg("walk")
        .output()
        .unwrap();
    assert!(!out.status.success());
}
