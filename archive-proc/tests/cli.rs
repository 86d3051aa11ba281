//! The `archive-proc` binary: help, export, stats, and clear errors (`serve`
//! is tested in `upload.rs`).

use archive_proc::{Archive, CSV_HEADER};
use std::process::{Command, Output};
use tests::archive_fixtures::{TempDb, episode};

fn run(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_archive-proc"))
        .args(args)
        .output()
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn help_explains_the_commands() {
    let out = run(&["--help".as_ref()]);
    assert!(out.status.success());
    let help = text(&out.stdout);
    for word in ["export", "stats", "serve", "SQLite", "uploads"] {
        assert!(help.contains(word), "{word} missing from:\n{help}");
    }
    let out = run(&["export".as_ref(), "--help".as_ref()]);
    assert!(text(&out.stdout).contains("--out"));
}

#[test]
fn export_and_stats_read_an_archive() {
    let db = TempDb::new("cli");
    {
        let mut archive = Archive::open(db.path()).unwrap();
        for i in 0..5 {
            archive.store(&episode(i % 2, u64::from(i), 3)).unwrap();
        }
    }
    let csv = db.sibling(".csv");
    let out = run(&[
        "export".as_ref(),
        "--db".as_ref(),
        db.path().as_os_str(),
        "--out".as_ref(),
        csv.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("15 interactions of 5 episodes"));
    let written = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(written.lines().count(), 16);
    assert_eq!(written.lines().next(), Some(CSV_HEADER));

    let out = run(&["stats".as_ref(), "--db".as_ref(), db.path().as_os_str()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stats = text(&out.stdout);
    for line in [
        "episodes: 5",
        "interactions: 15",
        "integrity: ok",
        "robots: 2",
        "robot 0: 3 episodes, 9 interactions",
    ] {
        assert!(stats.contains(line), "{line} missing from:\n{stats}");
    }
}

#[test]
fn errors_name_the_file_and_fail() {
    let db = TempDb::new("cli-missing");
    let out = run(&["stats".as_ref(), "--db".as_ref(), db.path().as_os_str()]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(err.contains(&db.path().display().to_string()), "{err}");
    assert!(err.contains("no such archive"), "{err}");
    // Nothing was created.
    assert!(!db.path().exists());

    std::fs::write(db.path(), b"garbage".repeat(1000)).unwrap();
    let out = run(&["stats".as_ref(), "--db".as_ref(), db.path().as_os_str()]);
    assert!(!out.status.success());
    assert!(text(&out.stderr).contains("not a colearn archive"));
}

#[test]
fn serve_refuses_a_file_that_is_not_an_archive() {
    let db = TempDb::new("cli-serve");
    std::fs::write(db.path(), b"garbage".repeat(1000)).unwrap();
    let out = run(&["serve".as_ref(), "--db".as_ref(), db.path().as_os_str()]);
    assert!(!out.status.success());
    assert!(text(&out.stderr).contains("not a colearn archive"));
}
