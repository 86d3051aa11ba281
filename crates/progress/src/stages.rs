//! Resumable stages of a long command (`colearn paper`, `colearn demo`, the
//! offline chain): the one resume mechanism of the workspace. A rerun skips
//! a stage that is current and redoes every stage after one that ran. A
//! stage is current in one of two ways, chosen by its caller:
//!
//! - [`Stages::run_checked`]: the caller has loaded the stage's outputs and
//!   checked them against the ids of the inputs it would be made from now
//!   (the offline artifacts record those ids), and passes the value if they
//!   match. Nothing else is trusted.
//! - [`Stages::run`]: for outputs that record nothing of their inputs (a
//!   figure, a report), a marker `DIR/stages/NAME.done` holds what the stage
//!   was run with (its key); the stage is current when its key matches, its
//!   outputs exist and no earlier stage ran in this invocation.
//!
//! Either way the marker also keeps the stage's wall time, so a report can
//! show what a skipped stage cost when it ran, and each stage tells its
//! reader one line when it begins, is skipped or ends. What a stage does is
//! its caller's.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::line;

/// The key a content-checked stage's marker holds (it records only time).
const CHECKED: &str = "content-checked";

/// One stage's record: its name, and the seconds it took when it last ran.
#[derive(Clone, Debug, PartialEq)]
pub struct StageTime {
    /// The stage.
    pub name: String,
    /// Wall seconds of the run that made its outputs (`None` when a
    /// current stage's time was never recorded: outputs made by a single
    /// stage's command, or before stages kept markers).
    pub seconds: Option<f64>,
    /// Whether this invocation ran it (or found it current).
    pub ran: bool,
}

/// The stages' bookkeeping: markers, story lines, timings.
#[derive(Debug)]
pub struct Stages {
    /// Where the markers go; `None` keeps no record (a single stage run on
    /// its own, whose currency is content-checked).
    markers: Option<PathBuf>,
    /// Prefixes the story lines (`paper`, `demo`).
    label: &'static str,
    /// Stages in all, for the `[i/n]` of the lines.
    total: usize,
    /// The stages begun so far.
    index: usize,
    /// A stage ran: every later marker-checked one must run too.
    dirty: bool,
    /// Each stage's record, in order.
    pub times: Vec<StageTime>,
}

impl Stages {
    /// The `total` stages of a run in `dir` (markers in `dir/stages`).
    pub fn new(dir: &Path, label: &'static str, total: usize) -> std::io::Result<Self> {
        let markers = dir.join("stages");
        std::fs::create_dir_all(&markers).map_err(|e| {
            std::io::Error::new(e.kind(), format!("creating {}: {e}", markers.display()))
        })?;
        Ok(Self {
            markers: Some(markers),
            ..Self::unrecorded(label, total)
        })
    }

    /// Stages that leave no marker: only [`Stages::run_checked`] can skip
    /// one (a [`Stages::run`] stage always runs).
    pub fn unrecorded(label: &'static str, total: usize) -> Self {
        Self {
            markers: None,
            label,
            total,
            index: 0,
            dirty: false,
            times: Vec::new(),
        }
    }

    /// What prefixes the lines.
    pub fn label(&self) -> &'static str {
        self.label
    }

    /// Whether a stage ran in this invocation (outputs made from it are
    /// stale).
    pub fn any_ran(&self) -> bool {
        self.dirty
    }

    /// Whether stage `name`'s marker says it last completed with `key`: a
    /// stage about to run for another reason (an output missing) may then
    /// keep the outputs that are there; otherwise they were made with other
    /// inputs and are stale.
    pub fn completed_with(&self, name: &str, key: &str) -> bool {
        self.recorded(name, key).is_some()
    }

    /// The tag of the next stage, `LABEL [i/n] NAME`, counting it.
    pub fn begin(&mut self, name: &str) -> String {
        self.index += 1;
        format!("{} [{}/{}] {name}", self.label, self.index, self.total)
    }

    /// Runs stage `name` unless its marker says it ran with `key`, every
    /// one of `outputs` exists and no earlier stage ran.
    pub fn run(
        &mut self,
        name: &str,
        key: &str,
        outputs: &[&Path],
        stage: impl FnOnce() -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let tag = self.begin(name);
        let current = self
            .recorded(name, key)
            .filter(|_| !self.dirty && outputs.iter().all(|p| p.exists()));
        if let Some(seconds) = current {
            self.skipped(&tag, name, Some(seconds));
            return Ok(());
        }
        self.execute(&tag, name, key, stage)
            .map_err(|e| e.context(format!("stage {name}")))
    }

    /// Runs stage `name` unless `current` holds its outputs, found current
    /// by the caller's check of their recorded inputs; returns them either
    /// way.
    pub fn run_checked<T, E>(
        &mut self,
        name: &str,
        current: Option<T>,
        stage: impl FnOnce() -> Result<T, E>,
    ) -> Result<T, E> {
        let tag = self.begin(name);
        if let Some(value) = current {
            let seconds = self.recorded(name, CHECKED);
            self.skipped(&tag, name, seconds);
            return Ok(value);
        }
        self.execute(&tag, name, CHECKED, stage)
    }

    /// As [`Stages::run_checked`], for a stage whose outputs no later stage
    /// reads (figures): running it does not make the later stages run.
    pub fn run_leaf<T, E>(
        &mut self,
        name: &str,
        current: Option<T>,
        stage: impl FnOnce() -> Result<T, E>,
    ) -> Result<T, E> {
        let dirty = self.dirty;
        let value = self.run_checked(name, current, stage);
        self.dirty = dirty;
        value
    }

    fn skipped(&mut self, tag: &str, name: &str, seconds: Option<f64>) {
        match seconds {
            Some(s) => line(&format!("{tag}: current ({}), skipped", human(s))),
            None => line(&format!("{tag}: current, skipped")),
        }
        self.times.push(StageTime {
            name: name.into(),
            seconds,
            ran: false,
        });
    }

    fn execute<T, E>(
        &mut self,
        tag: &str,
        name: &str,
        key: &str,
        stage: impl FnOnce() -> Result<T, E>,
    ) -> Result<T, E> {
        self.dirty = true;
        let marker = self.marker(name);
        if let Some(marker) = &marker {
            // A stage stopped half-way must not look finished.
            let _ = std::fs::remove_file(marker);
        }
        line(&format!("{tag}: running"));
        let start = Instant::now();
        let value = stage().inspect_err(|_| line(&format!("{tag}: failed")))?;
        let seconds = start.elapsed().as_secs_f64();
        if let Some(marker) = &marker
            && let Err(e) = std::fs::write(marker, format!("{key}\n{seconds}\n"))
        {
            // The outputs are made; only the record of this run is lost, so
            // the next run does this stage again.
            line(&format!(
                "{tag}: could not record the stage in {} ({e}); a rerun will run it again",
                marker.display()
            ));
        }
        line(&format!("{tag}: done in {}", human(seconds)));
        self.times.push(StageTime {
            name: name.into(),
            seconds: Some(seconds),
            ran: true,
        });
        Ok(value)
    }

    fn marker(&self, name: &str) -> Option<PathBuf> {
        self.markers
            .as_ref()
            .map(|dir| dir.join(format!("{name}.done")))
    }

    /// The seconds recorded for `name` if its marker holds `key`.
    fn recorded(&self, name: &str, key: &str) -> Option<f64> {
        let text = std::fs::read_to_string(self.marker(name)?).ok()?;
        let mut lines = text.lines();
        (lines.next() == Some(key))
            .then(|| lines.next().and_then(|s| s.parse::<f64>().ok()))
            .flatten()
    }
}

/// The recorded seconds of `times`, summed.
pub fn total_seconds(times: &[StageTime]) -> f64 {
    times.iter().filter_map(|t| t.seconds).sum()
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

    use anyhow::Result;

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
        let stages = Stages::new(&dir, "test", 2).unwrap();
        assert!(stages.completed_with("a", "seed 2") && !stages.completed_with("a", "seed 1"));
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

    #[test]
    fn a_content_checked_stage_is_skipped_by_its_check_and_makes_later_ones_run() {
        let dir = temp_dir("checked");
        let out = dir.join("b.out");
        let run = |current: Option<u32>| {
            let mut ran = Vec::new();
            let mut stages = Stages::new(&dir, "test", 2).unwrap();
            let value = stages
                .run_checked("a", current, || -> Result<u32> {
                    ran.push("a");
                    Ok(7)
                })
                .unwrap();
            stages
                .run("b", "k", &[&out], || {
                    ran.push("b");
                    Ok(std::fs::write(&out, "b")?)
                })
                .unwrap();
            (value, ran, stages.times)
        };
        let (value, ran, _) = run(None);
        assert_eq!((value, ran), (7, vec!["a", "b"]));
        // Found current: the caller's value, no work, b current too, and
        // a's recorded time comes back from its marker.
        let (value, ran, times) = run(Some(3));
        assert_eq!((value, ran), (3, vec![]));
        assert!(!times[0].ran && times[0].seconds.is_some());
        // Its check fails: it runs, and so must b although b's key matches.
        let (_, ran, _) = run(None);
        assert_eq!(ran, ["a", "b"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_leaf_stage_that_runs_leaves_the_later_stages_current() {
        let dir = temp_dir("leaf");
        let out = dir.join("b.out");
        let run = || {
            let mut ran = Vec::new();
            let mut stages = Stages::new(&dir, "test", 2).unwrap();
            stages
                .run_leaf("figure", None::<()>, || -> Result<()> {
                    ran.push("figure");
                    Ok(())
                })
                .unwrap();
            stages
                .run("b", "k", &[&out], || {
                    ran.push("b");
                    Ok(std::fs::write(&out, "b")?)
                })
                .unwrap();
            ran
        };
        assert_eq!(run(), ["figure", "b"]);
        assert_eq!(run(), ["figure"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unrecorded_stages_write_nothing_and_always_run_marker_stages() {
        let dir = temp_dir("unrecorded");
        let out = dir.join("a.out");
        std::fs::write(&out, "a").unwrap();
        let mut ran = 0;
        for _ in 0..2 {
            let mut stages = Stages::unrecorded("test", 1);
            stages
                .run("a", "k", &[&out], || {
                    ran += 1;
                    Ok(())
                })
                .unwrap();
        }
        assert_eq!(ran, 2);
        assert!(!dir.join("stages").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
