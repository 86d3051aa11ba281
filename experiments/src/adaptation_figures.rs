//! The adaptation experiment's CSV files and figures: the prediction error
//! against steps (Fig. 14, 16, 17) and the mixture weights (Fig. 15).

use figure::Drawn as _;
use std::io::Write;
use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use crate::adaptation::{AdaptationResults, ErrorCurves, WeightTraces};

/// Writes `errors.csv` (every repetition), `summary.csv` (mean and std per
/// environment, model and step) and `weights.csv` (each mixture's mean
/// weight per environment, step and component) into `dir`.
pub fn write_csv(results: &AdaptationResults, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut errors = std::io::BufWriter::new(std::fs::File::create(dir.join("errors.csv"))?);
    writeln!(errors, "environment,model,repetition,step,error")?;
    let mut summary = std::io::BufWriter::new(std::fs::File::create(dir.join("summary.csv"))?);
    writeln!(summary, "environment,model,step,mean,std")?;
    for c in &results.curves {
        for (r, curve) in c.errors.iter().enumerate() {
            for (t, e) in curve.iter().enumerate() {
                writeln!(errors, "{},{},{r},{t},{e}", c.environment, c.model)?;
            }
        }
        for (t, (m, s)) in c.summary().iter().enumerate() {
            writeln!(summary, "{},{},{t},{m},{s}", c.environment, c.model)?;
        }
    }
    errors.flush()?;
    summary.flush()?;
    let mut weights = std::io::BufWriter::new(std::fs::File::create(dir.join("weights.csv"))?);
    writeln!(weights, "environment,model,step,component,mean_weight")?;
    for w in &results.weights {
        let mean = w.mean();
        let last = mean.first().map_or(0, |m| m.len().saturating_sub(1));
        for (t, row) in mean.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                let name = if c == last {
                    "new".to_string()
                } else {
                    format!("cluster {c}")
                };
                writeln!(weights, "{},{},{t},{name},{v}", w.environment, w.model)?;
            }
        }
    }
    weights.flush()?;
    Ok(())
}

/// One panel per environment of `environments`: each model's mean error
/// against steps with a band of one standard deviation.
pub fn plot_errors(
    results: &AdaptationResults,
    environments: &[&str],
    title: &str,
    out: &Path,
) -> Result<()> {
    let (root, areas) = panel_grid(out, environments.len(), 400, title)?;
    for (env, area) in environments.iter().zip(areas) {
        let curves: Vec<&ErrorCurves> = results
            .curves
            .iter()
            .filter(|c| c.environment == *env)
            .collect();
        let steps = curves.first().map_or(1, |c| c.summary().len());
        let top = curves
            .iter()
            .flat_map(|c| c.summary())
            .map(|(m, s)| m + s)
            .fold(0.1_f64, f64::max);
        let mut chart = panel(&area, env, steps, top * 1.05, "mean squared error (m^2)")?;
        for (m, c) in curves.iter().enumerate() {
            figure::draw_mean_band(
                &mut chart,
                &c.summary(),
                figure::series_color(m),
                &c.model,
                Some(0.0),
            )
            .drawn()?;
        }
        draw_legend(&mut chart)?;
    }
    root.present().drawn()?;
    Ok(())
}

/// The mixtures' mean weights against steps, one panel per mixture model
/// (rows) and environment of `environments` (columns): the `shown` heaviest
/// clusters (by their largest mean weight) and the new situation; the rest
/// summed as "other clusters".
pub fn plot_weights(
    results: &AdaptationResults,
    environments: &[&str],
    shown: usize,
    out: &Path,
) -> Result<()> {
    figure::init();
    let mut models: Vec<&str> = Vec::new();
    for w in &results.weights {
        if !models.contains(&w.model.as_str()) {
            models.push(&w.model);
        }
    }
    let (cols, rows) = (environments.len().max(1), models.len().max(1));
    let root =
        BitMapBackend::new(out, (560 * cols as u32, 420 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let root = root
        .titled("Mixture weights against steps", (figure::FONT, 22))
        .drawn()?;
    let areas = root.split_evenly((rows, cols));
    let cells = models
        .iter()
        .flat_map(|m| environments.iter().map(move |e| (*m, *e)));
    for ((model, env), area) in cells.zip(areas) {
        let Some(trace) = results.weights_of(env, model) else {
            continue;
        };
        let series = weight_series(trace, shown);
        let steps = series.first().map_or(1, |(_, v)| v.len());
        let caption = format!("{env} ({model})");
        let mut chart = panel(&area, &caption, steps, 1.0, "mean weight")?;
        for (k, (name, values)) in series.into_iter().enumerate() {
            let colour = figure::series_color(k);
            chart
                .draw_series(LineSeries::new(
                    values.iter().enumerate().map(|(t, v)| (t as f64, *v)),
                    colour.stroke_width(2),
                ))
                .drawn()?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
        }
        draw_legend(&mut chart)?;
    }
    root.present().drawn()?;
    Ok(())
}

/// A drawing area of a PNG figure.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// A figure of `panels` panels, two to a row, each `height` pixels high,
/// under `title`: the root (to present once drawn) and the panels' areas.
pub(crate) fn panel_grid<'a>(
    out: &'a Path,
    panels: usize,
    height: u32,
    title: &str,
) -> Result<(Area<'a>, Vec<Area<'a>>)> {
    figure::init();
    let panels = panels.max(1);
    let cols = panels.min(2);
    let rows = panels.div_ceil(cols);
    let root =
        BitMapBackend::new(out, (560 * cols as u32, height * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let inner = root.titled(title, (figure::FONT, 22)).drawn()?;
    let areas = inner.split_evenly((rows, cols));
    Ok((root, areas))
}

/// A panel's axes: `steps` steps from 0 across, 0 to `top` up.
fn panel<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    steps: usize,
    top: f64,
    y_desc: &str,
) -> Result<ChartContext<'a, BitMapBackend<'b>, figure::Axes>> {
    steps_panel(
        area,
        caption,
        (steps.max(2) - 1) as f64,
        top,
        "steps",
        y_desc,
    )
}

/// A panel of one of the step figures (here and Fig. 18): 0 to `right`
/// across, 0 to `top` up.
pub(crate) fn steps_panel<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    right: f64,
    top: f64,
    x_desc: &str,
    y_desc: &str,
) -> Result<ChartContext<'a, BitMapBackend<'b>, figure::Axes>> {
    let chart = figure::Frame {
        caption,
        caption_size: 18,
        margin: 10,
        x_label_area: 35,
        y_label_area: 50,
        label_size: 13,
        x_desc,
        y_desc,
        ..figure::Frame::default()
    }
    .chart(area, 0.0..right, 0.0..top)?;
    Ok(chart)
}

/// The series labels of a panel.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, figure::Axes>,
) -> Result<()> {
    figure::Legend {
        font_size: 13,
        background: 0.85,
        border: 0.3,
        ..figure::Legend::default()
    }
    .draw(chart)?;
    Ok(())
}

/// The named series of [`plot_weights`].
fn weight_series(trace: &WeightTraces, shown: usize) -> Vec<(String, Vec<f64>)> {
    let mean = trace.mean();
    let Some(components) = mean.first().map(Vec::len) else {
        return Vec::new();
    };
    let clusters = components.saturating_sub(1);
    let peak = |c: usize| mean.iter().map(|row| row[c]).fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..clusters).collect();
    order.sort_by(|&a, &b| peak(b).total_cmp(&peak(a)));
    let (top, rest) = order.split_at(shown.min(clusters));
    let mut series: Vec<(String, Vec<f64>)> = top
        .iter()
        .map(|&c| (format!("cluster {c}"), mean.iter().map(|r| r[c]).collect()))
        .collect();
    if !rest.is_empty() {
        series.push((
            "other clusters".into(),
            mean.iter()
                .map(|r| rest.iter().map(|&c| r[c]).sum())
                .collect(),
        ));
    }
    series.push((
        "new situation".into(),
        mean.iter().map(|r| r[clusters]).collect(),
    ));
    series
}
