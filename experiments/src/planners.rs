//! Table II's planners side by side (`colearn experiment table2 --planner
//! colearn,risk`): per environment and model, each planner's steps,
//! collisions, distance travelled (Table II's measures, over the episodes
//! that reached the exit) and how many reached it, from the same starts,
//! with each planner's ratio to the first; the same pooled over the damaged
//! environments and over all; and a figure of collisions against steps.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use figure::Drawn as _;
use maze::Maze;
use plotters::prelude::*;

use crate::report::{EnvironmentResults, MeanStd, ModelResults};
use crate::table2::{MEASURES, PlannerKind, measure};

/// The measures compared: Table II's first three (the prediction error does
/// not depend on the planner's choice of rule, only on where it leads).
const COMPARED: usize = 3;

/// One row group of the comparison: an environment or a pool of them.
struct Group {
    name: String,
    /// Per planner (in the given order), per model, the episodes.
    results: Vec<Vec<ModelResults>>,
}

/// The groups: every environment, then the damaged ones pooled, then all.
fn groups(per_planner: &[(PlannerKind, Vec<EnvironmentResults>)]) -> Vec<Group> {
    let Some((_, first)) = per_planner.first() else {
        return Vec::new();
    };
    let mut groups: Vec<Group> = first
        .iter()
        .enumerate()
        .map(|(e, env)| Group {
            name: env.name.clone(),
            results: per_planner
                .iter()
                .map(|(_, all)| all[e].results.clone())
                .collect(),
        })
        .collect();
    let pool = |name: &str, keep: &dyn Fn(&EnvironmentResults) -> bool| -> Option<Group> {
        let chosen: Vec<usize> = (0..first.len()).filter(|&e| keep(&first[e])).collect();
        (chosen.len() > 1).then(|| Group {
            name: name.to_string(),
            results: per_planner
                .iter()
                .map(|(_, all)| {
                    all[chosen[0]]
                        .results
                        .iter()
                        .enumerate()
                        .map(|(m, r)| ModelResults {
                            model: r.model.clone(),
                            episodes: chosen
                                .iter()
                                .flat_map(|&e| all[e].results[m].episodes.iter().cloned())
                                .collect(),
                            weights: Vec::new(),
                        })
                        .collect()
                })
                .collect(),
        })
    };
    groups.extend(pool("damaged environments (pooled)", &|e| e.damaged));
    groups.extend(pool("all environments (pooled)", &|_| true));
    groups
}

fn cell(m: MeanStd, decimals: usize, r: &ModelResults) -> String {
    if m.count == 0 {
        format!("- (0 / {})", r.episodes.len())
    } else {
        format!(
            "{:.*} ± {:.*} ({} / {})",
            decimals,
            m.mean,
            decimals,
            m.std,
            r.reached(),
            r.episodes.len()
        )
    }
}

fn ratio(a: f64, b: f64) -> String {
    if b != 0.0 && a.is_finite() && b.is_finite() {
        format!("{:.2}", a / b)
    } else {
        "-".into()
    }
}

fn reached_fraction(r: &ModelResults) -> f64 {
    r.reached() as f64 / r.episodes.len().max(1) as f64
}

/// The comparison as markdown.
pub fn markdown(per_planner: &[(PlannerKind, Vec<EnvironmentResults>)], maze: &Maze) -> String {
    let names: Vec<&str> = per_planner.iter().map(|(p, _)| p.name()).collect();
    let base = names.first().copied().unwrap_or("");
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Planners compared, from the same starts: every measure over the episodes that reached the exit (n / N), as Table II's; ratio: a planner's mean over {base}'s (for reached, of the fractions that reached the exit).\n"
    );
    let _ = write!(out, "| environment | model | measure |");
    for n in &names {
        let _ = write!(out, " {n} |");
    }
    for n in names.iter().skip(1) {
        let _ = write!(out, " {n} / {base} |");
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "{}|",
        "|---".repeat(3 + names.len() + names.len().saturating_sub(1))
    );
    for g in groups(per_planner) {
        for (m, first) in g.results[0].iter().enumerate() {
            for (i, (measure_name, decimals)) in MEASURES.iter().take(COMPARED).enumerate() {
                let _ = write!(out, "| {} | {} | {measure_name} |", g.name, first.model);
                for per in &g.results {
                    let _ = write!(
                        out,
                        " {} |",
                        cell(measure(&per[m], maze, i), *decimals, &per[m])
                    );
                }
                let b = measure(first, maze, i).mean;
                for per in g.results.iter().skip(1) {
                    let _ = write!(out, " {} |", ratio(measure(&per[m], maze, i).mean, b));
                }
                let _ = writeln!(out);
            }
            let _ = write!(out, "| {} | {} | reached the exit |", g.name, first.model);
            for per in &g.results {
                let _ = write!(out, " {} / {} |", per[m].reached(), per[m].episodes.len());
            }
            for per in g.results.iter().skip(1) {
                let _ = write!(
                    out,
                    " {} |",
                    ratio(reached_fraction(&per[m]), reached_fraction(first))
                );
            }
            let _ = writeln!(out);
        }
    }
    out
}

/// The comparison as CSV: group, model, planner, measure, mean, std,
/// reached, episodes.
fn csv(per_planner: &[(PlannerKind, Vec<EnvironmentResults>)], maze: &Maze) -> String {
    let mut text = String::from("group,model,planner,measure,mean,std,reached,episodes\n");
    for g in groups(per_planner) {
        for (per, (planner, _)) in g.results.iter().zip(per_planner) {
            for r in per {
                for (i, (name, _)) in MEASURES.iter().take(COMPARED).enumerate() {
                    let m = measure(r, maze, i);
                    let _ = writeln!(
                        text,
                        "{},{},{},{name},{},{},{},{}",
                        g.name,
                        r.model,
                        planner.name(),
                        m.mean,
                        m.std,
                        r.reached(),
                        r.episodes.len()
                    );
                }
            }
        }
    }
    text
}

/// Collisions against steps (Table II's means) for each model and planner:
/// one point per environment, a model's colour, a planner's marker, and a
/// line from the first planner's point to each other's.
fn plot(per_planner: &[(PlannerKind, Vec<EnvironmentResults>)], out: &Path) -> Result<()> {
    figure::init();
    // (planner, model, steps, collisions) per environment.
    let mut points: Vec<(usize, usize, f64, f64)> = Vec::new();
    for (p, (_, all)) in per_planner.iter().enumerate() {
        for env in all {
            for (m, r) in env.results.iter().enumerate() {
                let (s, c) = (r.steps_to_exit(), r.collisions());
                if s.count > 0 {
                    points.push((p, m, s.mean, c.mean));
                }
            }
        }
    }
    let max_x = points.iter().map(|p| p.2).fold(1.0, f64::max) * 1.1;
    let max_y = points.iter().map(|p| p.3).fold(0.5, f64::max) * 1.15;
    let root = BitMapBackend::new(out, (900, 650)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: "Collisions against steps to the exit, per environment",
        x_desc: "steps to reach the exit (mean over the episodes that reached it)",
        y_desc: "collisions (mean)",
        ..figure::Frame::default()
    }
    .chart(&root, 0.0..max_x, 0.0..max_y)?;
    // A line from the first planner's point to each other's, per model and
    // environment (environments are in the same order for every planner).
    if let Some((_, base)) = per_planner.first() {
        for (_, other) in per_planner.iter().skip(1) {
            for (be, oe) in base.iter().zip(other) {
                for (m, (br, or)) in be.results.iter().zip(&oe.results).enumerate() {
                    let (bs, os) = (br.steps_to_exit(), or.steps_to_exit());
                    if bs.count > 0 && os.count > 0 {
                        let colour = figure::series_color(m);
                        chart
                            .draw_series(LineSeries::new(
                                [
                                    (bs.mean, br.collisions().mean),
                                    (os.mean, or.collisions().mean),
                                ],
                                colour.mix(0.5).stroke_width(1),
                            ))
                            .drawn()?;
                    }
                }
            }
        }
    }
    let models: Vec<String> = per_planner
        .first()
        .and_then(|(_, all)| all.first())
        .map(|e| e.results.iter().map(|r| r.model.clone()).collect())
        .unwrap_or_default();
    for (p, (planner, _)) in per_planner.iter().enumerate() {
        for (m, model) in models.iter().enumerate() {
            let colour = figure::series_color(m);
            let mine: Vec<(f64, f64)> = points
                .iter()
                .filter(|q| q.0 == p && q.1 == m)
                .map(|q| (q.2, q.3))
                .collect();
            let label = format!("{model}, {}", planner.name());
            let series = if p == 0 {
                chart
                    .draw_series(mine.iter().map(|&c| Circle::new(c, 6, colour.filled())))
                    .drawn()?
            } else {
                chart
                    .draw_series(
                        mine.iter()
                            .map(|&c| TriangleMarker::new(c, 7, colour.stroke_width(2))),
                    )
                    .drawn()?
            };
            if p == 0 {
                series
                    .label(label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
            } else {
                series.label(label).legend(move |(x, y)| {
                    TriangleMarker::new((x + 10, y), 6, colour.stroke_width(2))
                });
            }
        }
    }
    figure::Legend {
        position: SeriesLabelPosition::UpperLeft,
        ..figure::Legend::default()
    }
    .draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}

/// Writes planners.md, planners.csv and collisions-steps.png into `out`;
/// returns the markdown.
pub fn write(
    per_planner: &[(PlannerKind, Vec<EnvironmentResults>)],
    maze: &Maze,
    out: &Path,
) -> Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let text = markdown(per_planner, maze);
    for (name, content) in [
        ("planners.md", text.clone()),
        ("planners.csv", csv(per_planner, maze)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, content).with_context(|| format!("writing {}", path.display()))?;
        progress::line(&format!("wrote {}", path.display()));
    }
    let figure = out.join("collisions-steps.png");
    plot(per_planner, &figure)?;
    progress::line(&format!("wrote {}", figure.display()));
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::reached_after as model;

    fn env(name: &str, damaged: bool, steps: &[Option<usize>]) -> EnvironmentResults {
        EnvironmentResults {
            name: name.into(),
            paper_row: None,
            damaged,
            results: vec![model("rte", steps)],
        }
    }

    #[test]
    fn each_planner_beside_the_first_per_environment_and_pooled_over_the_damaged_ones() {
        let per_planner = vec![
            (
                PlannerKind::Colearn,
                vec![
                    env("env 1", false, &[Some(10), Some(20)]),
                    env("env 2", true, &[Some(40), None]),
                    env("env 3", true, &[Some(60), Some(20)]),
                ],
            ),
            (
                PlannerKind::Risk,
                vec![
                    env("env 1", false, &[Some(11), Some(21)]),
                    env("env 2", true, &[Some(44), Some(50)]),
                    env("env 3", true, &[Some(30), None]),
                ],
            ),
        ];
        let text = markdown(&per_planner, &Maze::paper());
        let row = |group: &str, measure: &str| {
            text.lines()
                .find(|l| l.starts_with(&format!("| {group} | rte | {measure}")))
                .unwrap_or_else(|| panic!("no {group} {measure} in\n{text}"))
                .to_string()
        };
        let steps = row("env 2", "steps");
        assert!(steps.contains("40.00 ± 0.00 (1 / 2)"), "{steps}");
        assert!(steps.contains("47.00 ± 4.24 (2 / 2)"), "{steps}");
        assert!(steps.ends_with(" 1.18 |"), "{steps}");
        // Damaged: env 2 and env 3 pooled; colearn 40, 60, 20 (mean 40),
        // risk 44, 50, 30 (mean 41.33).
        let pooled = row("damaged environments (pooled)", "steps");
        assert!(pooled.contains("40.00 ± 20.00 (3 / 4)"), "{pooled}");
        assert!(pooled.ends_with(" 1.03 |"), "{pooled}");
        let reached = row("damaged environments (pooled)", "reached");
        assert!(reached.contains("| 3 / 4 | 3 / 4 | 1.00 |"), "{reached}");
        assert!(text.contains("| all environments (pooled) | rte | steps"));
        let csv = csv(&per_planner, &Maze::paper());
        assert!(
            csv.contains("env 3,rte,risk,steps to reach the exit,30,"),
            "{csv}"
        );
    }
}
