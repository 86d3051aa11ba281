//! Fixtures of colearn's multi-process integration tests (`tests/tests/*.rs`):
//! the process binaries, built on demand, and the small data the tests feed
//! them. The tests themselves spawn the real binaries (`colearn`, `sim-proc`,
//! `learner-proc`, `planner-proc`, `archive-proc`) and kill, stop and swap
//! them; nothing here talks IPC.
//!
//! This crate must not hold logic of the system: only what a test needs to
//! start it and look at what it left.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub mod archive_fixtures;
pub mod offline_fixtures;

/// The packages whose binaries the tests spawn.
const PROCESS_PACKAGES: [&str; 6] = [
    "colearn",
    "sim-proc",
    "learner-proc",
    "planner-proc",
    "archive-proc",
    "uplink-proc",
];

/// The directory holding the process binaries, built for this test binary's
/// profile on first use.
///
/// Cargo builds the binaries of a package only for that package's own
/// integration tests, so this crate asks Cargo for them itself, once per
/// test process, with the test's profile: a no-op when `cargo test
/// --workspace` has already built them, a build of just those six binaries
/// after `cargo clean`. Cargo holds its build lock only while compiling, not
/// while tests run. Where the binaries are is read from Cargo's own report
/// of what it built (`--message-format=json`), so a custom target directory
/// or build target changes nothing.
pub fn binaries_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| match build_binaries() {
        Ok(dir) => dir,
        Err(why) => panic!("cannot build the process binaries: {why}"),
    })
}

/// The path of the process binary `name` (e.g. `"colearn"`), built if needed.
pub fn binary(name: &str) -> PathBuf {
    binaries_dir().join(name)
}

fn build_binaries() -> Result<PathBuf, String> {
    // This test runs as <target dir>[/<triple>]/<profile dir>/deps/<test>-<hash>.
    let exe = std::env::current_exe().map_err(|e| format!("no current executable: {e}"))?;
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .ok_or_else(|| format!("{} is not in a Cargo target directory", exe.display()))?;
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev",
        Some(other) => other,
        None => return Err(format!("{} has no name", profile_dir.display())),
    };
    let cargo = std::env::var_os("CARGO")
        .or_else(|| option_env!("CARGO").map(Into::into))
        .unwrap_or_else(|| "cargo".into());
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
    let mut command = Command::new(&cargo);
    command
        .args([
            "build",
            "--bins",
            "--message-format=json-render-diagnostics",
        ])
        .args(["--profile", profile, "--manifest-path"])
        .arg(&manifest)
        .stderr(std::process::Stdio::inherit());
    // The test's own target directory (Cargo marks its root with
    // CACHEDIR.TAG), and its build target if it has one, so that the
    // binaries come from the same build as the test.
    let above = profile_dir.parent();
    if let Some(root) = above.filter(|d| d.join("CACHEDIR.TAG").exists()) {
        command.env("CARGO_TARGET_DIR", root);
    } else if let Some((root, triple)) = above.and_then(|d| {
        let root = d.parent().filter(|r| r.join("CACHEDIR.TAG").exists())?;
        Some((root, d.file_name()?))
    }) {
        command
            .env("CARGO_TARGET_DIR", root)
            .arg("--target")
            .arg(triple);
    }
    for package in PROCESS_PACKAGES {
        command.args(["-p", package]);
    }
    let out = command
        .output()
        .map_err(|e| format!("cannot run {}: {e}", Path::new(&cargo).display()))?;
    if !out.status.success() {
        return Err(format!("{command:?} failed ({})", out.status));
    }
    // The directory of the `colearn` executable Cargo reports: the
    // supervisor finds the other processes beside it.
    let colearn = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .filter(|m| m["reason"] == "compiler-artifact" && m["target"]["name"] == "colearn")
        .find_map(|m| m["executable"].as_str().map(PathBuf::from))
        .ok_or_else(|| format!("{command:?} reported no colearn executable"))?;
    let dir = colearn
        .parent()
        .ok_or_else(|| format!("{} has no directory", colearn.display()))?;
    for name in [
        "sim-proc",
        "learner-proc",
        "planner-proc",
        "archive-proc",
        "uplink-proc",
    ] {
        if !dir.join(name).exists() {
            return Err(format!("{name} is not beside {}", colearn.display()));
        }
    }
    Ok(dir.to_path_buf())
}

/// A fresh directory for one test, in the system's temporary directory.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("colearn-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
    dir
}

/// A small repertoire (48 random gaits, seed 5), quick to build.
pub fn tiny_repertoire() -> dynamics::Repertoire {
    use map_elites::{MapElitesConfig, Preset, RunOptions};
    let config = MapElitesConfig {
        initial_population: 48,
        iterations: 0,
        ..MapElitesConfig::preset(Preset::Quick, 5)
    };
    let mut repertoire = match map_elites::run(&config, &RunOptions::default(), |_| {}) {
        Ok(outcome) => outcome.repertoire,
        Err(e) => panic!("building the tiny repertoire: {e}"),
    };
    // Two perturbed executions per gait: a baseline, cheaply.
    let threads = parallel::default_threads();
    match offline::baseline::measure(&repertoire, 2, 5, threads, &|_| {}) {
        Ok(b) => repertoire
            .set_baselines(b)
            .unwrap_or_else(|e| panic!("tiny repertoire baselines: {e}")),
        Err(e) => panic!("measuring the tiny repertoire's baselines: {e}"),
    }
    repertoire
}
