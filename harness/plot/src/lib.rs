//! plot: every figure diabench draws goes through this crate — the report's charts
//! (`bench::plots`), the training loss curve (`cli train`) and the map pictures
//! (`scene::render`).
//!
//! - [`Svg`]: one writer for SVG documents (escaping, shapes, text);
//! - [`Chart`]: the shared chart frame (title, axes, ticks, labels) and its data → pixel
//!   mapping, drawn into an [`Svg`] or a raster [`Canvas`];
//! - [`Canvas`]: lines and a built-in pixel font, encoded as PNG.
//!
//! Why not `plotters`: its SVG backend would do, but its bitmap backend draws text only
//! with a system font (font-kit) or a font file shipped in the repo, and the PNG must be
//! drawn on a bare CI machine. Two backends for one figure kind would be two homes again.

pub mod chart;
pub mod raster;
pub mod svg;

pub use chart::{Chart, Labels, Series};
pub use raster::{Canvas, Rgb};
pub use svg::{Anchor, Stroke, Svg, TextStyle, escape};

/// The series colours of every chart (Tableau 10), in order.
pub const PALETTE: [&str; 6] = [
    "#e15759", "#4e79a7", "#59a14f", "#f28e2b", "#b07aa1", "#76b7b2",
];

/// The colour of series `i`.
pub fn colour(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// `#rrggbb` of an RGB colour.
pub fn hex([r, g, b]: Rgb) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}
