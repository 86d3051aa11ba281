//! Progress of a long stage, told the way its reader can see it: on a
//! terminal an `indicatif` bar; otherwise (output piped to a file, a CI log)
//! a plain line at least every [`LINE_EVERY`] while updates come, and one
//! when it ends, since a bar is invisible there and a run would otherwise
//! say nothing for minutes.
//!
//! It knows nothing of what the stage does. [`stages`] is the bookkeeping
//! of a command made of stages: which are current, which must run.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

pub mod stages;
pub use stages::{StageTime, Stages, human, total_seconds};

/// The longest silence between two progress lines off a terminal (while
/// the stage reports progress).
pub const LINE_EVERY: Duration = Duration::from_secs(30);

/// One line of a command's story (a stage begun, skipped or done): the one
/// place library code writes for its reader, to stderr beside the progress
/// lines, so that stdout stays the command's result.
pub fn line(text: &str) {
    eprintln!("{text}");
}

/// A long stage's progress.
#[derive(Debug)]
pub struct Progress {
    label: String,
    len: u64,
    started: Instant,
    /// On a terminal: the bar.
    bar: Option<ProgressBar>,
    /// Off a terminal: position, message and when the last line went out.
    plain: Mutex<Plain>,
}

#[derive(Debug)]
struct Plain {
    position: u64,
    message: String,
    last_line: Instant,
}

impl Progress {
    /// The progress of `len` steps of `label`; `unit` names a step in the
    /// bar (`it`, `episodes`).
    pub fn new(label: &str, unit: &str, len: u64) -> Self {
        Self::with_output(label, unit, len, std::io::stderr().is_terminal())
    }

    /// As [`Progress::new`], with a bar or lines as told.
    pub fn with_output(label: &str, unit: &str, len: u64, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = ProgressBar::new(len);
            bar.set_style(
                ProgressStyle::with_template(&format!(
                    "{{elapsed_precise}} {label:<12} [{{bar:30}}] {unit} {{pos}}/{{len}} {{msg}} (eta {{eta}})"
                ))
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar
        });
        let now = Instant::now();
        Self {
            label: label.to_owned(),
            len,
            started: now,
            bar,
            plain: Mutex::new(Plain {
                position: 0,
                message: String::new(),
                last_line: now,
            }),
        }
    }

    /// Steps done so far.
    pub fn set_position(&self, position: u64) {
        match &self.bar {
            Some(bar) => bar.set_position(position),
            None => self.update(|p| p.position = position),
        }
    }

    /// `n` more steps done.
    pub fn inc(&self, n: u64) {
        match &self.bar {
            Some(bar) => bar.inc(n),
            None => self.update(|p| p.position += n),
        }
    }

    /// What the stage says about itself now (shown after the count).
    pub fn set_message(&self, message: impl Into<String>) {
        let message = message.into();
        match &self.bar {
            Some(bar) => bar.set_message(message),
            None => self.update(|p| p.message = message),
        }
    }

    /// The stage is over: the bar is cleared, or a last line printed.
    pub fn finish(&self) {
        match &self.bar {
            Some(bar) => bar.finish_and_clear(),
            None => {
                if let Ok(plain) = self.plain.lock() {
                    eprintln!("{}", self.line(&plain));
                }
            }
        }
    }

    fn update(&self, change: impl FnOnce(&mut Plain)) {
        // A poisoned lock only loses progress lines, never the stage.
        let Ok(mut plain) = self.plain.lock() else {
            return;
        };
        change(&mut plain);
        if plain.last_line.elapsed() >= LINE_EVERY {
            plain.last_line = Instant::now();
            eprintln!("{}", self.line(&plain));
        }
    }

    /// The plain line: `label: 12/100 message (34 s)`.
    fn line(&self, plain: &Plain) -> String {
        let mut line = format!("{}: {}/{}", self.label, plain.position, self.len);
        if !plain.message.is_empty() {
            line.push(' ');
            line.push_str(&plain.message);
        }
        line.push_str(&format!(" ({:.0} s)", self.started.elapsed().as_secs_f64()));
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_a_terminal_the_line_says_the_count_and_the_message() {
        let p = Progress::with_output("map-elites", "it", 100, false);
        p.set_position(12);
        p.set_message("cells 40");
        let plain = p.plain.lock().unwrap();
        assert!(p.line(&plain).starts_with("map-elites: 12/100 cells 40 ("));
    }
}
