//! plot: every figure diabench draws goes through this crate — the report's charts
//! (`bench::plots`), the training loss curve (`cli train`) and the map pictures
//! (`scene::render`).
//!
//! - [`Svg`]: one writer for SVG documents (escaping, shapes, text);
//! - [`Chart`]: the shared chart frame (title, axes, ticks, labels) and its data → pixel
//!   mapping, drawn into an [`Svg`] or a raster [`Canvas`];
//! - [`Legend`]: a boxed column of entries right of a chart's plot box, never over its
//!   data;
//! - [`Canvas`]: lines and a built-in pixel font, encoded as PNG;
//! - [`inspect`]: reading an SVG back (tick labels per axis, legend boxes, data marks)
//!   for tests of figures.
//!
//! Why not `plotters`: its SVG backend would do, but its bitmap backend draws text only
//! with a system font (font-kit) or a font file shipped in the repo, and the PNG must be
//! drawn on a bare CI machine. Two backends for one figure kind would be two homes again.

pub mod chart;
pub mod inspect;
pub mod legend;
pub mod raster;
pub mod svg;

pub use chart::{Chart, Labels, Series};
pub use legend::{Entry, Legend, Mark};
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

/// "Nice" tick values (1, 2, 2.5 or 5 × 10^k apart) inside `lo ..= hi`, at most about
/// `count` + 1 of them, with the decimals their step needs.
pub fn nice_ticks(lo: f64, hi: f64, count: usize) -> (Vec<f64>, usize) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (if lo.is_finite() { vec![lo] } else { Vec::new() }, 2);
    }
    let raw = span / count.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw * 0.999)
        .unwrap_or(10.0 * magnitude);
    let decimals = (0..6)
        .find(|&d| {
            let scaled = step * 10f64.powi(d);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(6) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    (ticks, decimals)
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

    #[test]
    fn nice_ticks_are_round_and_inside_the_range() {
        assert_eq!(
            nice_ticks(0.0, 1.0, 4),
            (vec![0.0, 0.25, 0.5, 0.75, 1.0], 2)
        );
        assert_eq!(nice_ticks(-6.3, 0.0, 4), (vec![-6.0, -4.0, -2.0, 0.0], 0));
        let (t, d) = nice_ticks(-0.37, 0.81, 5);
        assert_eq!((t.len(), d), (5, 2), "{t:?}");
        assert!(t.iter().all(|v| (-0.37..=0.81).contains(v)));
        assert_eq!(nice_ticks(-3.2, 41.0, 4).0, vec![0.0, 20.0, 40.0]);
        assert_eq!(nice_ticks(2.0, 2.0, 4).0, vec![2.0]);
    }
}
