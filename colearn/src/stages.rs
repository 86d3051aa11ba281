//! Resumable stages of a long command (`colearn paper`, `colearn demo`):
//! each finished stage leaves a marker in `DIR/stages/NAME.done` holding
//! what it was run with (its key) and how long it took. A rerun skips a
//! stage whose key matches and whose outputs exist, and reruns every stage
//! after one that ran. A progress line per stage. This module owns only the
//! bookkeeping; what a stage does is its caller's.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};

/// One stage's record: its name, and the seconds it took when it last ran.
#[derive(Clone, Debug)]
pub struct StageTime {
    /// The stage.
    pub name: String,
    /// Wall seconds of the run that made its outputs.
    pub seconds: f64,
    /// Whether this invocation ran it (or found it current).
    pub ran: bool,
}

/// The stages' bookkeeping: markers, progress lines, timings.
#[derive(Debug)]
pub struct Stages {
    markers: PathBuf,
    /// Prefixes the progress lines (`paper`, `demo`).
    label: &'static str,
    /// Stages in all, for the `[i/n]` of the progress lines.
    total: usize,
    /// The stages begun so far.
    index: usize,
    /// A stage ran: every later one must run too.
    dirty: bool,
    /// Each stage's record, in order.
    pub times: Vec<StageTime>,
}

impl Stages {
    /// The stages of a run in `dir` (markers in `dir/stages`).
    pub fn new(dir: &Path, label: &'static str, total: usize) -> Result<Self> {
        let markers = dir.join("stages");
        std::fs::create_dir_all(&markers)
            .with_context(|| format!("creating {}", markers.display()))?;
        Ok(Self {
            markers,
            label,
            total,
            index: 0,
            dirty: false,
            times: Vec::new(),
        })
    }

    /// What prefixes the progress lines.
    pub fn label(&self) -> &'static str {
        self.label
    }

    /// The progress tag of the next stage, `LABEL [i/n] NAME`, counting it.
    pub fn begin(&mut self, name: &str) -> String {
        self.index += 1;
        format!("{} [{}/{}] {name}", self.label, self.index, self.total)
    }

    /// Runs stage `name` unless its marker says it ran with `key` and
    /// `outputs` exist (and no earlier stage ran).
    pub fn run(
        &mut self,
        name: &str,
        key: &str,
        outputs: &[&Path],
        stage: impl FnOnce() -> Result<()>,
    ) -> Result<()> {
        let tag = self.begin(name);
        let marker = self.markers.join(format!("{name}.done"));
        let recorded = std::fs::read_to_string(&marker).ok().and_then(|m| {
            let mut lines = m.lines();
            (lines.next() == Some(key))
                .then(|| lines.next().and_then(|s| s.parse::<f64>().ok()))
                .flatten()
        });
        if let Some(seconds) =
            recorded.filter(|_| !self.dirty && outputs.iter().all(|p| p.exists()))
        {
            eprintln!("{tag}: current ({}), skipped", human(seconds));
            self.times.push(StageTime {
                name: name.into(),
                seconds,
                ran: false,
            });
            return Ok(());
        }
        self.dirty = true;
        // A stage stopped half-way must not look finished.
        let _ = std::fs::remove_file(&marker);
        eprintln!("{tag}...");
        let start = Instant::now();
        stage().with_context(|| format!("stage {name}"))?;
        let seconds = start.elapsed().as_secs_f64();
        std::fs::write(&marker, format!("{key}\n{seconds}\n"))
            .with_context(|| format!("writing {}", marker.display()))?;
        eprintln!("{tag}: done in {}", human(seconds));
        self.times.push(StageTime {
            name: name.into(),
            seconds,
            ran: true,
        });
        Ok(())
    }
}

/// `12.3 s` or `4 min 05 s`.
pub fn human(seconds: f64) -> String {
    if seconds < 60.0 {
        format!("{seconds:.1} s")
    } else {
        let s = seconds.round() as u64;
        format!("{} min {:02} s", s / 60, s % 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("colearn-stages-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Runs the stages `a` then `b` (each writing its output file), and
    /// returns which of them ran.
    fn run_two(dir: &Path, key_a: &str, key_b: &str) -> Vec<&'static str> {
        let mut ran = Vec::new();
        let mut stages = Stages::new(dir, "test", 2).unwrap();
        let (out_a, out_b) = (dir.join("a.out"), dir.join("b.out"));
        stages
            .run("a", key_a, &[&out_a], || {
                ran.push("a");
                Ok(std::fs::write(&out_a, "a")?)
            })
            .unwrap();
        stages
            .run("b", key_b, &[&out_b], || {
                ran.push("b");
                Ok(std::fs::write(&out_b, "b")?)
            })
            .unwrap();
        ran
    }

    #[test]
    fn a_rerun_skips_current_stages_and_reruns_after_a_change() {
        let dir = temp_dir("stages");
        assert_eq!(run_two(&dir, "seed 1", "x"), ["a", "b"]);
        assert_eq!(run_two(&dir, "seed 1", "x"), Vec::<&str>::new());
        // b's options changed: only b runs.
        assert_eq!(run_two(&dir, "seed 1", "y"), ["b"]);
        // a's changed: b runs after it even though its key matches.
        assert_eq!(run_two(&dir, "seed 2", "y"), ["a", "b"]);
        // An output removed by hand makes its stage (and the rest) run.
        std::fs::remove_file(dir.join("a.out")).unwrap();
        assert_eq!(run_two(&dir, "seed 2", "y"), ["a", "b"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_stage_leaves_no_marker() {
        let dir = temp_dir("failed");
        let out = dir.join("a.out");
        let mut stages = Stages::new(&dir, "test", 1).unwrap();
        stages
            .run("a", "k", &[&out], || Ok(std::fs::write(&out, "a")?))
            .unwrap();
        // The same stage with new options fails half-way: its old marker
        // must not make the next run skip it.
        let mut stages = Stages::new(&dir, "test", 1).unwrap();
        let failed = stages.run("a", "k2", &[&out], || anyhow::bail!("stopped"));
        assert!(failed.is_err());
        let mut ran = false;
        let mut stages = Stages::new(&dir, "test", 1).unwrap();
        stages
            .run("a", "k", &[&out], || {
                ran = true;
                Ok(())
            })
            .unwrap();
        assert!(ran, "the stage ran again after a failure");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
