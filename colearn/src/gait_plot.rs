//! Top-view trajectories of a few gaits, as a PNG.

use figure::Drawn as _;
use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use robot::Environment;
use robot::Genes;
use robot::{Execution, execute};

/// Executes every gait in `environment` and draws their trajectories from the
/// common start pose (x forward, y left), one colour per gait.
pub fn plot_gaits(genes: &[Genes], environment: &Environment, seed: u64, out: &Path) -> Result<()> {
    let executions = genes
        .iter()
        .map(|g| execute(g, environment, seed))
        .collect::<Result<Vec<Execution>, _>>()?;
    plot_executions(&executions, &environment.to_string(), out)
}

/// Draws executions' trajectories on one square, equal-aspect chart.
pub fn plot_executions(executions: &[Execution], title: &str, out: &Path) -> Result<()> {
    figure::init();
    let extent = executions
        .iter()
        .flat_map(|e| e.trajectory.iter())
        .fold(0.5_f64, |m, p| m.max(p.x.abs()).max(p.y.abs()))
        * 1.1;
    let root = BitMapBackend::new(out, (900, 900)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: &format!("Ant trajectories over 4 s ({title})"),
        caption_size: 22,
        x_desc: "x (forward at start)",
        y_desc: "y (left at start)",
        light_lines: Some(2),
        ..figure::Frame::default()
    }
    .chart(&root, -extent..extent, -extent..extent)?;
    for (i, e) in executions.iter().enumerate() {
        let color = figure::series_color(i);
        let points: Vec<(f64, f64)> = e.trajectory.iter().map(|p| (p.x, p.y)).collect();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(3)))
            .drawn()?
            .label(format!(
                "gait {i}: d = ({:.2}, {:.2}), yaw {:+.0} deg",
                e.displacement[0],
                e.displacement[1],
                e.yaw_change.to_degrees()
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        if let Some(&(x, y)) = points.last() {
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 6, color.filled())))
                .drawn()?;
        }
    }
    chart
        .draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            8,
            BLACK.stroke_width(2),
        )))
        .drawn()?;
    figure::Legend {
        background: 0.85,
        position: SeriesLabelPosition::UpperLeft,
        ..figure::Legend::default()
    }
    .draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}
