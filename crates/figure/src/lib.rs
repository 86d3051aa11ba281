//! Shared set-up for colearn's PNG figures.
//!
//! Plotters draws text only with a registered font; this crate embeds DejaVu
//! Sans (through the `dejavu` crate) so that every figure has its labels on any
//! machine, with no system font packages. It also holds the small palette the
//! figures share, so plots of the same things look the same everywhere.
//!
//! It must not know what is being plotted: no robots, mazes or models here.

use std::sync::Once;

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
