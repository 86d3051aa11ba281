//! Table II: the maze results of several models over the same starts.
//! Every measure is over the episodes that reached the exit (the paper's
//! "to reach the exit"), whose count stands beside it.

use std::fmt::Write as _;
use std::io::{self, Write};

use maze::Maze;

use crate::episode::EpisodeRecord;

/// One environment's results (Table II's rows of one environment).
#[derive(Clone, Debug)]
pub struct EnvironmentResults {
    /// Its name (`env 1` ...).
    pub name: String,
    /// Its row in the paper's Table II (0 for env 1), if it is one of Table
    /// I's environments.
    pub paper_row: Option<usize>,
    /// Whether a leg is damaged there.
    pub damaged: bool,
    /// Per model, its episodes.
    pub results: Vec<ModelResults>,
}

/// Mean and sample standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for fewer than two values).
    pub std: f64,
    /// Values averaged.
    pub count: usize,
}

impl MeanStd {
    /// Of `values` (NaN if empty).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self {
            mean,
            std,
            count: n,
        }
    }
}

/// One model's episodes.
#[derive(Clone, Debug)]
pub struct ModelResults {
    /// The model's name.
    pub model: String,
    /// Its episodes, one per start, in start order.
    pub episodes: Vec<EpisodeRecord>,
    /// A mixture's weights behind every step's table, by (episode, step);
    /// empty for a model that is no mixture, or where nobody kept them.
    pub weights: Vec<learner_proc::weights_log::StepWeights>,
}

impl ModelResults {
    /// Episodes that reached the exit.
    pub fn reached(&self) -> usize {
        self.episodes
            .iter()
            .filter(|e| e.steps_to_exit.is_some())
            .count()
    }

    /// Steps to the exit over the episodes that reached it.
    pub fn steps_to_exit(&self) -> MeanStd {
        let v: Vec<f64> = self
            .episodes
            .iter()
            .filter_map(|e| e.steps_to_exit.map(|s| s as f64))
            .collect();
        MeanStd::of(&v)
    }

    fn over_reached(&self, f: impl Fn(&EpisodeRecord) -> f64) -> MeanStd {
        MeanStd::of(
            &self
                .episodes
                .iter()
                .filter(|e| e.steps_to_exit.is_some())
                .map(f)
                .collect::<Vec<_>>(),
        )
    }

    /// Collisions per episode that reached the exit.
    pub fn collisions(&self) -> MeanStd {
        self.over_reached(|e| e.collisions() as f64)
    }

    /// Distance travelled to the exit per episode that reached it.
    pub fn travelled(&self, maze: &Maze) -> MeanStd {
        self.over_reached(|e| e.travelled(maze))
    }

    /// Prediction RMSE per episode that reached the exit.
    pub fn prediction_rmse(&self) -> MeanStd {
        self.over_reached(EpisodeRecord::prediction_rmse)
    }
}

fn cell(m: MeanStd, decimals: usize) -> String {
    if m.count == 0 {
        "-".into()
    } else {
        format!("{:.*} ± {:.*}", decimals, m.mean, decimals, m.std)
    }
}

/// The table as text, one column per model; the measures over the
/// episodes that reached the exit in `maze`.
pub fn table(results: &[ModelResults], maze: &Maze) -> String {
    let mut rows: Vec<(String, Vec<String>)> = vec![
        ("".into(), results.iter().map(|r| r.model.clone()).collect()),
        (
            "reached the exit".into(),
            results
                .iter()
                .map(|r| format!("{} / {}", r.reached(), r.episodes.len()))
                .collect(),
        ),
        (
            "steps to reach the exit (of those)".into(),
            results.iter().map(|r| cell(r.steps_to_exit(), 2)).collect(),
        ),
        (
            "number of collisions (of those)".into(),
            results.iter().map(|r| cell(r.collisions(), 2)).collect(),
        ),
        (
            "distance travelled to the exit".into(),
            results.iter().map(|r| cell(r.travelled(maze), 3)).collect(),
        ),
        (
            "prediction error, RMSE (of those)".into(),
            results
                .iter()
                .map(|r| cell(r.prediction_rmse(), 3))
                .collect(),
        ),
    ];
    let first = rows
        .iter()
        .map(|(h, _)| h.chars().count())
        .max()
        .unwrap_or(0);
    let widths: Vec<usize> = (0..results.len())
        .map(|i| {
            rows.iter()
                .map(|(_, c)| c[i].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for (i, (head, cells)) in rows.iter_mut().enumerate() {
        let _ = write!(out, "{head:<first$}");
        for (c, w) in cells.iter().zip(&widths) {
            let _ = write!(out, "  {c:>w$}");
        }
        out.push('\n');
        if i == 0 {
            out.push_str(&"-".repeat(first + widths.iter().map(|w| w + 2).sum::<usize>()));
            out.push('\n');
        }
    }
    out
}

/// One CSV row per episode: model, start, outcome and the four measures
/// (travelled: to the exit in `maze` if the episode reached it).
pub fn write_episodes_csv(
    results: &[ModelResults],
    maze: &Maze,
    mut out: impl Write,
) -> io::Result<()> {
    writeln!(
        out,
        "model,start,start_x,start_y,start_theta,reached_exit,steps_used,steps_to_exit,collisions,travelled,prediction_rmse"
    )?;
    for r in results {
        for (i, e) in r.episodes.iter().enumerate() {
            writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{}",
                r.model,
                i,
                e.start.x,
                e.start.y,
                e.start.theta,
                e.steps_to_exit.is_some(),
                e.steps_used(),
                e.steps_to_exit.map_or(String::new(), |s| s.to_string()),
                e.collisions(),
                e.travelled(maze),
                e.prediction_rmse()
            )?;
        }
    }
    Ok(())
}

/// The table's figures as CSV: one row per model and measure (each over
/// the episodes that reached the exit).
pub fn write_summary_csv(
    results: &[ModelResults],
    maze: &Maze,
    mut out: impl Write,
) -> io::Result<()> {
    writeln!(out, "model,measure,mean,std,count")?;
    for r in results {
        for (name, m) in [
            ("steps_to_exit", r.steps_to_exit()),
            ("collisions", r.collisions()),
            ("travelled", r.travelled(maze)),
            ("prediction_rmse", r.prediction_rmse()),
        ] {
            writeln!(out, "{},{name},{},{},{}", r.model, m.mean, m.std, m.count)?;
        }
        writeln!(
            out,
            "{},reached_exit,{},0,{}",
            r.model,
            r.reached(),
            r.episodes.len()
        )?;
    }
    Ok(())
}

/// One CSV row per executed gait: what was predicted, what happened.
pub fn write_steps_csv(results: &[ModelResults], mut out: impl Write) -> io::Result<()> {
    writeln!(
        out,
        "model,start,step,steps_used,gait,predicted_dx,predicted_dy,observed_dx,observed_dy,collided,collision_piece,x,y,theta,effective_distance"
    )?;
    for r in results {
        for (i, e) in r.episodes.iter().enumerate() {
            for (k, s) in e.steps.iter().enumerate() {
                writeln!(
                    out,
                    "{},{i},{k},{},{},{},{},{},{},{},{},{},{},{},{}",
                    r.model,
                    s.steps_used,
                    s.gait,
                    s.predicted[0],
                    s.predicted[1],
                    s.observed[0],
                    s.observed[1],
                    s.collided,
                    s.collision_piece.map_or(String::new(), |p| p.to_string()),
                    s.pose.x,
                    s.pose.y,
                    s.pose.theta,
                    s.effective_distance
                )?;
            }
        }
    }
    Ok(())
}

/// `model`'s results of episodes without steps that reached the exit after
/// `steps_to_exit[i]` steps (or not): the reports' tests.
#[cfg(test)]
pub(crate) fn reached_after(model: &str, steps_to_exit: &[Option<usize>]) -> ModelResults {
    ModelResults {
        model: model.into(),
        episodes: steps_to_exit
            .iter()
            .map(|&s| EpisodeRecord {
                start: maze::Pose::default(),
                steps: Vec::new(),
                steps_to_exit: s,
            })
            .collect(),
        weights: Vec::new(),
    }
}
