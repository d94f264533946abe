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

/// The series colours of every chart, in order: Okabe & Ito's eight colour-blind-safe
/// colours (black last), then four of Paul Tol's "muted" scheme, so that up to twelve
/// series (the DIAs of a busy probability plot) never share a colour.
pub const PALETTE: [&str; 12] = [
    "#0072b2", "#d55e00", "#009e73", "#e69f00", "#cc79a7", "#56b4e9", "#f0e442", "#000000",
    "#332288", "#882255", "#117733", "#999933",
];

/// A tick label with `decimals` digits that never reads "-0.0" (a value that rounds to
/// zero is zero).
pub fn tick_label(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => text,
    }
}

/// The colour of series `i`.
pub fn colour(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// `#rrggbb` of an RGB colour.
pub fn hex([r, g, b]: Rgb) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twelve_distinct_colours_and_no_negative_zero_ticks() {
        let mut colours = PALETTE.to_vec();
        colours.sort_unstable();
        colours.dedup();
        assert_eq!(colours.len(), 12);
        assert_eq!(tick_label(-0.0, 1), "0.0");
        assert_eq!(tick_label(-0.04, 1), "0.0");
        assert_eq!(tick_label(-0.06, 1), "-0.1");
        assert_eq!(tick_label(2.345, 2), "2.35");
    }
}
