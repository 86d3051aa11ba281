//! Shared set-up for colearn's PNG figures.
//!
//! Plotters draws text only with a registered font; this crate embeds DejaVu
//! Sans (through the `dejavu` crate) so that every figure has its labels on any
//! machine, with no system font packages. It also holds the small palette the
//! figures share, so plots of the same things look the same everywhere.
//!
//! It must not know what is being plotted: no robots, mazes or models here.

use std::sync::Once;

mod frame;
pub use frame::{Frame, Legend};

use plotters::style::{FontStyle, RGBColor, register_font};

/// The font family name figures use in `("sans-serif", size)` text styles.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font. Idempotent and cheap after the first call;
/// call it before drawing any text.
pub fn init() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TrueType file; if registration ever
        // fails, figures lose their text but still render.
        let _ = register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A figure could not be drawn: plotters' error as text (its error types
/// are generic over the drawing backend, so every figure maps them alike).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlotError {}

/// `.drawn()?` on any plotters result: its error as a [`PlotError`], which
/// `?` turns into the caller's error type (`anyhow`, ...).
pub trait Drawn<T> {
    /// The result, its error as text.
    fn drawn(self) -> Result<T, PlotError>;
}

impl<T, E: std::fmt::Display> Drawn<T> for Result<T, E> {
    fn drawn(self) -> Result<T, PlotError> {
        self.map_err(|e| PlotError(e.to_string()))
    }
}

/// A qualitative palette (Tableau 10) for series that must be told apart.
pub const SERIES: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of series `i`, cycling through [`SERIES`].
pub fn series_color(i: usize) -> RGBColor {
    SERIES[i % SERIES.len()]
}

/// Axes of f64 against f64, as every line figure here has.
pub type Axes = plotters::coord::cartesian::Cartesian2d<
    plotters::coord::types::RangedCoordf64,
    plotters::coord::types::RangedCoordf64,
>;

/// Draws a mean curve over x = 0, 1, 2, ... (`stats[i]` is the mean and the
/// standard deviation at x = i) with a faint band of one standard deviation
/// either side (cut at `floor` below, if given), labelled `label` for the
/// legend.
pub fn draw_mean_band<DB: plotters::prelude::DrawingBackend>(
    chart: &mut plotters::prelude::ChartContext<'_, DB, Axes>,
    stats: &[(f64, f64)],
    colour: RGBColor,
    label: &str,
    floor: Option<f64>,
) -> Result<(), plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>> {
    use plotters::prelude::{Color, LineSeries, PathElement, Polygon};
    let low = |m: f64, s: f64| floor.map_or(m - s, |f| (m - s).max(f));
    let band: Vec<(f64, f64)> = stats
        .iter()
        .enumerate()
        .map(|(i, (m, s))| (i as f64, m + s))
        .chain(
            stats
                .iter()
                .enumerate()
                .rev()
                .map(|(i, (m, s))| (i as f64, low(*m, *s))),
        )
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.15))))?;
    chart
        .draw_series(LineSeries::new(
            stats.iter().enumerate().map(|(i, (m, _))| (i as f64, *m)),
            colour.stroke_width(2),
        ))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
    Ok(())
}
