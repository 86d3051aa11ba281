//! The repertoire as the paper's Fig. 7: each filled cell of the grid
//! coloured by its elite's fitness.

use figure::Drawn as _;
use std::path::Path;

use anyhow::Result;
use dynamics::Repertoire;
use plotters::prelude::*;

/// Draws `repertoire` to a PNG at `out`.
pub fn plot_repertoire(repertoire: &Repertoire, title: &str, out: &Path) -> Result<()> {
    figure::init();
    let grid = repertoire.grid();
    let [w, h] = grid.cell_size();
    let (lo, hi) = repertoire
        .gaits()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), g| {
            (lo.min(g.fitness), hi.max(g.fitness))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let colour = |f: f64| ViridisRGB::get_color_normalized(f, lo, lo + span);

    let root = BitMapBackend::new(out, (1000, 860)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let (main, bar) = root.split_horizontally(860);
    let mut chart = figure::Frame {
        caption: title,
        caption_size: 22,
        x_desc: "final x displacement (forward)",
        y_desc: "final y displacement (left)",
        light_lines: Some(1),
        ..figure::Frame::default()
    }
    .chart(&main, grid.min[0]..grid.max[0], grid.min[1]..grid.max[1])?;
    chart
        .draw_series(repertoire.gaits().iter().map(|g| {
            let [cx, cy] = grid.cell_centre(g.cell);
            Rectangle::new(
                [(cx - w / 2.0, cy - h / 2.0), (cx + w / 2.0, cy + h / 2.0)],
                colour(g.fitness).filled(),
            )
        }))
        .drawn()?;

    // Colour bar.
    let mut bar_chart = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(70)
        .caption("fitness", (figure::FONT, 16))
        .build_cartesian_2d(0.0..1.0, lo..lo + span)
        .drawn()?;
    bar_chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .label_style((figure::FONT, 13))
        .draw()
        .drawn()?;
    let steps = 100;
    bar_chart
        .draw_series((0..steps).map(|i| {
            let a = lo + span * i as f64 / steps as f64;
            let b = lo + span * (i + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], colour(a).filled())
        }))
        .drawn()?;
    root.present().drawn()?;
    Ok(())
}
