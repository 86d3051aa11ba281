//! The `learner-proc` binary refuses bad input clearly (and, as an
//! integration test, makes `cargo test` build the binary the live-pipeline
//! tests spawn).

use std::process::Command;

#[test]
fn a_missing_repertoire_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_learner-proc"))
        .args(["--repertoire", "/nonexistent/colearn.rep"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/colearn.rep"), "{err}");
}

#[test]
fn help_explains_the_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_learner-proc"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for option in ["--repertoire", "--model", "--namespace"] {
        assert!(text.contains(option), "{text}");
    }
}
