//! Latency of the live pipeline, per hop and around the control loop, from
//! the per-step timestamps each process writes (CLOCK_MONOTONIC, one clock
//! for every process on the machine).
//!
//! For step `k` of an episode: the simulator sends interaction `k` (t0), the
//! learner receives it (t1) and sends table `k+1` (t2), the planner receives
//! the table (t3) and sends command `k+1` (t4), the simulator receives it
//! (t5). Hops are t1-t0, t3-t2, t5-t4; the loop is t5-t0, and the loop less
//! the learner's and planner's own computation is the three hops together.
//! Physics is outside the loop (it runs after t5).

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use hdrhistogram::Histogram;

/// One measured quantity.
#[derive(Debug)]
pub struct Measure {
    /// What it is.
    pub name: &'static str,
    /// Nanoseconds.
    pub histogram: Histogram<u64>,
}

impl Measure {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            // 1 ns to 60 s at 3 significant figures.
            histogram: Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .expect("valid histogram bounds"),
        }
    }

    fn add(&mut self, ns: u64) {
        self.histogram.saturating_record(ns.max(1));
    }

    fn us(&self, quantile: f64) -> f64 {
        self.histogram.value_at_quantile(quantile) as f64 / 1e3
    }
}

type Rows = HashMap<(u64, u64), (u64, u64)>;

/// Reads every `ROLE-PID.csv` of `role` in `dir`.
fn read_role(dir: &Path, role: &str) -> Result<Rows> {
    let mut rows = Rows::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if !(name.starts_with(&format!("{role}-")) && name.ends_with(".csv")) {
            continue;
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        for line in text.lines().skip(1) {
            let v: Vec<u64> = line.split(',').filter_map(|f| f.parse().ok()).collect();
            if let [e, s, a, b] = v[..] {
                // Two processes in one step (a swap): keep the earlier.
                rows.entry((e, s))
                    .and_modify(|r| {
                        if b < r.1 {
                            *r = (a, b)
                        }
                    })
                    .or_insert((a, b));
            }
        }
    }
    Ok(rows)
}

/// Joins the processes' timestamps in `dir` into the measures.
pub fn measure(dir: &Path) -> Result<Vec<Measure>> {
    let sim = read_role(dir, "sim")?;
    let learner = read_role(dir, "learner")?;
    let planner = read_role(dir, "planner")?;
    let mut m = [
        Measure::new("interaction: simulator -> learner"),
        Measure::new("learner computation"),
        Measure::new("prediction table: learner -> planner"),
        Measure::new("planner computation"),
        Measure::new("command: planner -> simulator"),
        Measure::new("loop: interaction sent -> next command received"),
        Measure::new("loop less the learner and planner computation"),
    ];
    for (&(e, k), &(t0, t5)) in &sim {
        let (Some(&(t1, t2)), Some(&(t3, t4))) = (learner.get(&(e, k)), planner.get(&(e, k + 1)))
        else {
            continue;
        };
        if !(t0 <= t1 && t1 <= t2 && t2 <= t3 && t3 <= t4 && t4 <= t5) {
            continue; // a replayed or duplicated step: not a clean loop
        }
        m[0].add(t1 - t0);
        m[1].add(t2 - t1);
        m[2].add(t3 - t2);
        m[3].add(t4 - t3);
        m[4].add(t5 - t4);
        m[5].add(t5 - t0);
        m[6].add((t1 - t0) + (t3 - t2) + (t5 - t4));
    }
    Ok(m.into())
}

/// The measures of several robots' runs (each [`measure`]'s, in its
/// order) as one, each histogram the union of theirs.
pub fn merge(runs: Vec<Vec<Measure>>) -> Vec<Measure> {
    let mut runs = runs.into_iter();
    let Some(mut all) = runs.next() else {
        return Vec::new();
    };
    for run in runs {
        for (into, m) in all.iter_mut().zip(run) {
            // Same bounds on both sides: adding cannot fail.
            let _ = into.histogram.add(&m.histogram);
        }
    }
    all
}

/// The measures as a text table (microseconds).
pub fn table(measures: &[Measure]) -> String {
    let mut out = format!(
        "{:<50} {:>7} {:>9} {:>9} {:>9}\n",
        "latency (us)", "count", "p50", "p99", "max"
    );
    for m in measures {
        out.push_str(&format!(
            "{:<50} {:>7} {:>9.1} {:>9.1} {:>9.1}\n",
            m.name,
            m.histogram.len(),
            m.us(0.5),
            m.us(0.99),
            m.histogram.max() as f64 / 1e3
        ));
    }
    out
}

/// Writes the measures as CSV.
pub fn write_csv(measures: &[Measure], path: &Path) -> Result<()> {
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    writeln!(out, "measure,count,p50_us,p99_us,max_us")?;
    for m in measures {
        writeln!(
            out,
            "{},{},{},{},{}",
            m.name,
            m.histogram.len(),
            m.us(0.5),
            m.us(0.99),
            m.histogram.max() as f64 / 1e3
        )?;
    }
    Ok(())
}
