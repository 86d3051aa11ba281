//! A chart's frame, set up one way for every figure: caption, margins,
//! label areas, axes over `f64`, the mesh and its labels, and the legend
//! box ([`Legend`]). The figures differ only in the sizes and texts these
//! hold; the defaults are the ones most of them use.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::{
    BLACK, ChartBuilder, ChartContext, Color, DrawingArea, DrawingBackend, SeriesLabelPosition,
    WHITE,
};

use crate::{Axes, Drawn, FONT, PlotError};

/// How a chart's frame is laid out (sizes in pixels) and labelled.
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    /// The title above the chart.
    pub caption: &'a str,
    /// Its font size.
    pub caption_size: u32,
    /// Space around the chart.
    pub margin: u32,
    /// Height of the x axis' label area.
    pub x_label_area: u32,
    /// Width of the y axis' label area.
    pub y_label_area: u32,
    /// Font size of the axes' labels and descriptions.
    pub label_size: u32,
    /// The x axis' description.
    pub x_desc: &'a str,
    /// The y axis' description.
    pub y_desc: &'a str,
    /// Light grid lines between two bold ones (plotters' default if `None`).
    pub light_lines: Option<usize>,
    /// Draw the grid (else only the axes and their labels).
    pub mesh: bool,
    /// How many labels the x axis has (plotters' choice if `None`).
    pub x_labels: Option<usize>,
    /// How an x label reads (the value as plotters prints it if `None`).
    pub x_label_formatter: Option<&'a dyn Fn(&f64) -> String>,
}

impl std::fmt::Debug for Frame<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame")
            .field("caption", &self.caption)
            .field("x_desc", &self.x_desc)
            .field("y_desc", &self.y_desc)
            .finish_non_exhaustive()
    }
}

impl Default for Frame<'_> {
    fn default() -> Self {
        Self {
            caption: "",
            caption_size: 20,
            margin: 15,
            x_label_area: 45,
            y_label_area: 55,
            label_size: 15,
            x_desc: "",
            y_desc: "",
            light_lines: None,
            mesh: true,
            x_labels: None,
            x_label_formatter: None,
        }
    }
}

impl Frame<'_> {
    /// The chart over `x` by `y` on `area`, its frame drawn.
    pub fn chart<'b, DB: DrawingBackend + 'b>(
        &self,
        area: &'b DrawingArea<DB, Shift>,
        x: Range<f64>,
        y: Range<f64>,
    ) -> Result<ChartContext<'b, DB, Axes>, PlotError> {
        let mut chart = ChartBuilder::on(area)
            .caption(self.caption, (FONT, self.caption_size))
            .margin(self.margin)
            .x_label_area_size(self.x_label_area)
            .y_label_area_size(self.y_label_area)
            .build_cartesian_2d(x, y)
            .drawn()?;
        let mut mesh = chart.configure_mesh();
        if !self.mesh {
            mesh.disable_mesh();
        }
        if let Some(n) = self.x_labels {
            mesh.x_labels(n);
        }
        if let Some(f) = self.x_label_formatter {
            mesh.x_label_formatter(f);
        }
        if let Some(n) = self.light_lines {
            mesh.max_light_lines(n);
        }
        if !self.x_desc.is_empty() {
            mesh.x_desc(self.x_desc);
        }
        if !self.y_desc.is_empty() {
            mesh.y_desc(self.y_desc);
        }
        mesh.label_style((FONT, self.label_size)).draw().drawn()?;
        Ok(chart)
    }
}

/// The series' labels in a box: white at `background` opacity over the
/// chart, a black border at `border` opacity.
#[derive(Clone, Debug, PartialEq)]
pub struct Legend {
    /// The labels' font size.
    pub font_size: u32,
    /// Opacity of the box's white.
    pub background: f64,
    /// Opacity of its black border.
    pub border: f64,
    /// Where the box goes.
    pub position: SeriesLabelPosition,
}

impl Default for Legend {
    fn default() -> Self {
        Self {
            font_size: 15,
            background: 0.8,
            border: 1.0,
            // plotters' own default.
            position: SeriesLabelPosition::MiddleRight,
        }
    }
}

impl Legend {
    /// Draws the labels of `chart`'s series.
    pub fn draw<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<'a, DB, Axes>,
    ) -> Result<(), PlotError> {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(self.background))
            .border_style(BLACK.mix(self.border))
            .label_font((FONT, self.font_size))
            .position(self.position.clone())
            .draw()
            .drawn()
    }
}
