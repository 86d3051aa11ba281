//! Fig. 8-11 of the paper from the offline artifacts.

use figure::Drawn as _;
use std::path::Path;

use anyhow::Result;
use dynamics::{DistortionBasis, Repertoire, RepresentationBasis, fit_arc};
use plotters::prelude::*;

use crate::baseline::DEFAULT_ENVIRONMENT;
use crate::execution;
use crate::seeds::{Stage, derive};

/// Gaits drawn in Fig. 8 (Sec. V-C: "6 elementary policies").
pub const FIG8_GAITS: usize = 6;

/// The files [`all`] draws in its folder.
pub const FILES: [&str; 4] = ["fig08.png", "fig09.png", "fig10.png", "fig11.png"];

/// Draws Fig. 8 to 11 into `dir` as [`FILES`].
pub fn all(measured: &Repertoire, basis: &DistortionBasis, dir: &Path, seed: u64) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    fig08(measured, &dir.join(FILES[0]), seed)?;
    curves(
        basis,
        |b| &b.error_all,
        |b| b.size_all,
        &format!(
            "Fig. 9: endpoint error against basis size ({} gaits)",
            basis.gaits
        ),
        &dir.join(FILES[1]),
    )?;
    curves(
        basis,
        |b| &b.error_kept,
        |b| b.size,
        &format!(
            "Fig. 10: the same after filtering ({} of {} gaits)",
            basis.kept.len(),
            basis.gaits
        ),
        &dir.join(FILES[2]),
    )?;
    fig11(measured, basis, &dir.join(FILES[3]))
}

/// Six gaits spread over the repertoire by distance travelled (the 1/7 to
/// 6/7 quantiles), each executed once in the default environment, with the
/// arc fitted to its trajectory dashed.
fn fig08(measured: &Repertoire, out: &Path, seed: u64) -> Result<()> {
    figure::init();
    let mut order: Vec<usize> = (0..measured.len()).collect();
    let dist = |i: usize| {
        let d = measured.gaits()[i]
            .baseline
            .map_or([0.0; 2], |b| b.displacement);
        d[0].hypot(d[1])
    };
    order.sort_by(|&a, &b| dist(a).total_cmp(&dist(b)));
    let picks: Vec<usize> = (1..=FIG8_GAITS)
        .filter_map(|k| order.get(k * order.len() / (FIG8_GAITS + 1)).copied())
        .collect();
    let mut paths = Vec::new();
    for &g in &picks {
        let s = derive(seed, Stage::Baseline, &[u64::MAX, g as u64]);
        let (_, trajectory) = execution::run(&measured.gaits()[g], g, &DEFAULT_ENVIRONMENT, s)?;
        let arc = fit_arc(&trajectory)?.params;
        let fitted: Vec<(f64, f64)> = trajectory
            .iter()
            .map(|p| {
                let [x, y] = arc.position_at(p.t);
                (x, y)
            })
            .collect();
        let actual: Vec<(f64, f64)> = trajectory.iter().map(|p| (p.x, p.y)).collect();
        paths.push((g, actual, fitted));
    }
    let extent = paths
        .iter()
        .flat_map(|(_, a, f)| a.iter().chain(f))
        .fold(0.5_f64, |m, &(x, y)| m.max(x.abs()).max(y.abs()))
        * 1.1;
    let root = BitMapBackend::new(out, (900, 860)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: "Fig. 8: six gaits in the default environment, arc fits dashed",
        x_desc: "x (m, forward)",
        y_desc: "y (m, left)",
        ..figure::Frame::default()
    }
    .chart(&root, -extent..extent, -extent..extent)?;
    for (k, (g, actual, fitted)) in paths.iter().enumerate() {
        let colour = figure::series_color(k);
        chart
            .draw_series(LineSeries::new(
                actual.iter().copied(),
                colour.stroke_width(2),
            ))
            .drawn()?
            .label(format!("gait {g}"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(
                fitted.iter().copied(),
                6,
                4,
                colour.stroke_width(2),
            ))
            .drawn()?;
    }
    figure::Legend {
        font_size: 14,
        ..figure::Legend::default()
    }
    .draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}

/// An error-curve figure: both representations, their chosen sizes marked.
fn curves(
    basis: &DistortionBasis,
    curve: impl Fn(&RepresentationBasis) -> &Vec<f64>,
    chosen: impl Fn(&RepresentationBasis) -> usize,
    title: &str,
    out: &Path,
) -> Result<()> {
    figure::init();
    let series = [("displacement", &basis.displacement), ("arc", &basis.arc)];
    let max_s = series
        .iter()
        .map(|(_, b)| curve(b).len())
        .max()
        .unwrap_or(1);
    let top = series
        .iter()
        .flat_map(|(_, b)| curve(b).iter().copied())
        .fold(0.0_f64, f64::max)
        * 1.1;
    let root = BitMapBackend::new(out, (900, 600)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: title,
        y_label_area: 65,
        x_desc: "basis size s",
        y_desc: "mean squared endpoint error (m^2)",
        ..figure::Frame::default()
    }
    .chart(&root, 0.5..max_s as f64 + 0.5, 0.0..top.max(1e-9))?;
    for (k, (name, b)) in series.iter().enumerate() {
        let colour = figure::series_color(k);
        let points: Vec<(f64, f64)> = curve(b)
            .iter()
            .enumerate()
            .map(|(i, &e)| ((i + 1) as f64, e))
            .collect();
        let s = chosen(b);
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
            .drawn()?
            .label(format!("{name} (elbow s = {s})"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .drawn()?;
        if let Some(&p) = points.get(s - 1) {
            chart
                .draw_series(std::iter::once(Circle::new(p, 9, colour.stroke_width(2))))
                .drawn()?;
        }
    }
    figure::Legend::default().draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}

/// The kept repertoire in task space (its cells coloured by fitness), the
/// dropped gaits' cells in grey.
fn fig11(measured: &Repertoire, basis: &DistortionBasis, out: &Path) -> Result<()> {
    figure::init();
    let grid = measured.grid();
    let [w, h] = grid.cell_size();
    let kept: std::collections::HashSet<usize> = basis.kept.iter().map(|&i| i as usize).collect();
    let (lo, hi) = measured
        .gaits()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| {
            (l.min(g.fitness), h.max(g.fitness))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let root = BitMapBackend::new(out, (860, 860)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: &format!(
            "Fig. 11: kept repertoire ({} of {} gaits; dropped in grey)",
            kept.len(),
            measured.len()
        ),
        x_desc: "final x displacement (forward)",
        y_desc: "final y displacement (left)",
        light_lines: Some(1),
        ..figure::Frame::default()
    }
    .chart(&root, grid.min[0]..grid.max[0], grid.min[1]..grid.max[1])?;
    chart
        .draw_series(measured.gaits().iter().enumerate().map(|(i, g)| {
            let [cx, cy] = grid.cell_centre(g.cell);
            let colour = if kept.contains(&i) {
                ViridisRGB::get_color_normalized(g.fitness, lo, lo + span).filled()
            } else {
                RGBColor(200, 200, 200).filled()
            };
            Rectangle::new(
                [(cx - w / 2.0, cy - h / 2.0), (cx + w / 2.0, cy + h / 2.0)],
                colour,
            )
        }))
        .drawn()?;
    root.present().drawn()?;
    Ok(())
}
