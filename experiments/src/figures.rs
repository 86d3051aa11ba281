//! The maze figures: trajectories in the maze (like Fig. 19) and effective
//! distance against steps (every episode of one environment, and Fig. 18's
//! mean and spread per environment).

use figure::Drawn as _;
use std::path::Path;

use anyhow::Result;
use maze::Maze;
use plotters::prelude::*;

use crate::report::ModelResults;

/// Draws the maze and, for every model, its episode from the first start:
/// executed paths solid, collisions dashed in the model's colour with a red end.
pub fn plot_trajectories(maze: &Maze, results: &[ModelResults], out: &Path) -> Result<()> {
    plot_first_episodes(maze, results, "Maze runs from the first start", out)
}

/// [`plot_trajectories`] with the title `title` (Fig. 19).
pub fn plot_first_episodes(
    maze: &Maze,
    results: &[ModelResults],
    title: &str,
    out: &Path,
) -> Result<()> {
    figure::init();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in maze.boundary() {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    let pad = 1.0;
    let (w, h) = (hi[0] - lo[0] + 2.0 * pad, hi[1] - lo[1] + 2.0 * pad);
    let px = 1200u32;
    let py = ((f64::from(px) - 80.0) * h / w) as u32 + 110;
    let root = BitMapBackend::new(out, (px, py)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: title,
        caption_size: 22,
        margin: 10,
        x_label_area: 35,
        y_label_area: 45,
        label_size: 14,
        mesh: false,
        ..figure::Frame::default()
    }
    .chart(&root, lo[0] - pad..hi[0] + pad, lo[1] - pad..hi[1] + pad)?;
    for wall in maze.walls() {
        chart
            .draw_series(LineSeries::new(
                [(wall.a.x, wall.a.y), (wall.b.x, wall.b.y)],
                BLACK.stroke_width(3),
            ))
            .drawn()?;
    }
    let exit = maze.exit();
    chart
        .draw_series(LineSeries::new(
            [(exit.a.x, exit.a.y), (exit.b.x, exit.b.y)],
            GREEN.stroke_width(3),
        ))
        .drawn()?;
    chart
        .draw_series(LineSeries::new(
            maze.path().points().iter().map(|p| (p.x, p.y)),
            BLACK.mix(0.25).stroke_width(1),
        ))
        .drawn()?;
    let start = maze.start_area();
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(start.min.x, start.min.y), (start.max.x, start.max.y)],
            BLUE.mix(0.6).stroke_width(1),
        )))
        .drawn()?;

    for (m, r) in results.iter().enumerate() {
        let Some(episode) = r.episodes.first() else {
            continue;
        };
        let colour = figure::series_color(m);
        let mut at = episode.start.position();
        for step in &episode.steps {
            let points = std::iter::once((at.x, at.y)).chain(step.path.iter().map(|p| (p.x, p.y)));
            if step.collided {
                chart
                    .draw_series(DashedLineSeries::new(
                        points,
                        4,
                        4,
                        colour.mix(0.35).stroke_width(2),
                    ))
                    .drawn()?;
                if let Some(end) = step.path.last() {
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            (end.x, end.y),
                            5,
                            RED.stroke_width(2),
                        )))
                        .drawn()?;
                }
            } else {
                chart
                    .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                    .drawn()?;
                at = step.pose.position();
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (at.x, at.y),
                        3,
                        colour.filled(),
                    )))
                    .drawn()?;
            }
        }
        let label = format!(
            "{}: {} steps, {} collisions{}",
            r.model,
            episode.steps_used(),
            episode.collisions(),
            if episode.steps_to_exit.is_some() {
                ""
            } else {
                " (no exit)"
            }
        );
        chart
            .draw_series(std::iter::once(Circle::new(
                (episode.start.x, episode.start.y),
                5,
                colour.filled(),
            )))
            .drawn()?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    // The maze alone (Fig. 12) has no legend.
    if !results.is_empty() {
        figure::Legend {
            background: 0.9,
            position: SeriesLabelPosition::Coordinate(
                (f64::from(px) * 0.22) as i32,
                (f64::from(py) * 0.32) as i32,
            ),
            ..figure::Legend::default()
        }
        .draw(&mut chart)?;
    }
    root.present().drawn()?;
    Ok(())
}

/// Effective distance against steps for every episode (thin) and the mean
/// over episodes at each step (thick), one colour per model.
pub fn plot_progress(maze: &Maze, results: &[ModelResults], out: &Path) -> Result<()> {
    figure::init();
    let max_steps = results
        .iter()
        .flat_map(|r| r.episodes.iter().map(|e| e.steps_used()))
        .max()
        .unwrap_or(1)
        .max(1);
    let exit = maze.exit_distance();
    let root = BitMapBackend::new(out, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: "Progress through the maze",
        caption_size: 22,
        x_desc: "steps (a collision costs two)",
        y_desc: "effective distance",
        light_lines: Some(1),
        ..figure::Frame::default()
    }
    .chart(&root, 0.0..max_steps as f64, 0.0..exit * 1.05)?;
    chart
        .draw_series(LineSeries::new(
            [(0.0, exit), (max_steps as f64, exit)],
            GREEN.stroke_width(2),
        ))
        .drawn()?;
    for (m, r) in results.iter().enumerate() {
        let colour = figure::series_color(m);
        let curves = progress_curves(maze, r);
        for c in &curves {
            chart
                .draw_series(LineSeries::new(
                    c.iter().enumerate().map(|(i, &d)| (i as f64, d)),
                    colour.mix(0.25).stroke_width(1),
                ))
                .drawn()?;
        }
        let mean: Vec<(f64, f64)> = (0..=max_steps)
            .map(|i| (i as f64, mean_std_at(&curves, i).0))
            .collect();
        chart
            .draw_series(LineSeries::new(mean, colour.stroke_width(3)))
            .drawn()?
            .label(format!("{} (mean of {})", r.model, curves.len()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    figure::Legend {
        background: 0.9,
        position: SeriesLabelPosition::LowerRight,
        ..figure::Legend::default()
    }
    .draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}

/// Each episode of `r` as a step curve: its effective distance in `maze`
/// after each used step (a collision's two steps hold the same value).
fn progress_curves(maze: &Maze, r: &ModelResults) -> Vec<Vec<f64>> {
    r.episodes
        .iter()
        .map(|e| {
            let mut curve = vec![maze.effective_distance(e.start.position())];
            for s in &e.steps {
                while curve.len() <= s.steps_used {
                    curve.push(s.effective_distance);
                }
            }
            curve
        })
        .collect()
}

/// Mean and standard deviation over `curves` at step `i`; an episode that
/// ended holds its last value.
fn mean_std_at(curves: &[Vec<f64>], i: usize) -> (f64, f64) {
    let v: Vec<f64> = curves
        .iter()
        .filter(|c| !c.is_empty())
        .map(|c| c[i.min(c.len() - 1)])
        .collect();
    let m = crate::report::MeanStd::of(&v);
    (m.mean, m.std)
}

/// Fig. 18: effective distance against steps, one panel per environment:
/// each model's mean over its episodes with a band of one standard
/// deviation, and the exit's effective distance.
pub fn plot_effective_distance(
    maze: &Maze,
    environments: &[crate::report::EnvironmentResults],
    out: &Path,
) -> Result<()> {
    let (root, areas) = crate::adaptation_figures::panel_grid(
        out,
        environments.len(),
        420,
        "Effective distance against steps (Fig. 18)",
    )?;
    let exit = maze.exit_distance();
    for (env, area) in environments.iter().zip(areas) {
        let max_steps = env
            .results
            .iter()
            .flat_map(|r| r.episodes.iter().map(|e| e.steps_used()))
            .max()
            .unwrap_or(1)
            .max(1);
        let mut chart = crate::adaptation_figures::steps_panel(
            &area,
            &env.name,
            max_steps as f64,
            exit * 1.1,
            "steps (a collision costs two)",
            "effective distance",
        )?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, exit), (max_steps as f64, exit)],
                BLACK.mix(0.4).stroke_width(1),
            ))
            .drawn()?;
        for (m, r) in env.results.iter().enumerate() {
            let curves = progress_curves(maze, r);
            let stats: Vec<(f64, f64)> = (0..=max_steps).map(|i| mean_std_at(&curves, i)).collect();
            figure::draw_mean_band(&mut chart, &stats, figure::series_color(m), &r.model, None)
                .drawn()?;
        }
        figure::Legend {
            font_size: 13,
            background: 0.85,
            border: 0.3,
            position: SeriesLabelPosition::LowerRight,
        }
        .draw(&mut chart)?;
    }
    root.present().drawn()?;
    Ok(())
}
