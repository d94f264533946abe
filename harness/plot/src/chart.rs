//! The chart frame every line chart shares: a plot box inside a margin, a y range, the
//! title, axes, ticks and labels, and the mapping from data to pixels.

use crate::legend::{Entry, GAP, Legend};
use crate::raster::{Canvas, Rgb};
use crate::svg::{Anchor, Stroke, Svg, TextStyle};

/// The class of x-axis tick labels (`inspect::tick_labels` finds them by it).
pub const TICK_X: &str = "plot-tick-x";
/// The class of y-axis tick labels.
pub const TICK_Y: &str = "plot-tick-y";

/// A chart's size, margin and y range; x is given as a fraction of the box (0 … 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chart {
    pub width: f64,
    pub height: f64,
    pub pad: f64,
    /// Data values at the bottom and top of the box.
    pub y_range: (f64, f64),
    /// Width of the legend column right of the plot box (0: none); part of `width`.
    pub legend: f64,
}

/// One named line of a chart: points as (x fraction, y value); non-finite values are
/// left out of the line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub colour: Rgb,
    pub points: Vec<(f64, f64)>,
}

/// The texts around a chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Labels<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
}

impl Chart {
    /// The report's charts: 560 × 360, values 0 … 1.
    pub const fn unit(width: f64, height: f64, pad: f64) -> Self {
        Self {
            width,
            height,
            pad,
            y_range: (0.0, 1.0),
            legend: 0.0,
        }
    }

    /// A y range that holds every finite value of `series` (1 wide when they are equal).
    pub fn fitting(width: f64, height: f64, pad: f64, series: &[Series]) -> Self {
        let (lo, hi) = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let y_range = if hi > lo {
            (lo, hi)
        } else if lo.is_finite() {
            (lo.min(0.0), lo.min(0.0) + 1.0)
        } else {
            (0.0, 1.0)
        };
        Self {
            width,
            height,
            pad,
            y_range,
            legend: 0.0,
        }
    }

    /// The same chart with its y range.
    pub const fn with_y_range(self, lo: f64, hi: f64) -> Self {
        Self {
            y_range: (lo, hi),
            ..self
        }
    }

    /// The same plot box with a column right of it that holds `legend` (the chart grows
    /// wider by the column; nothing of the box moves).
    pub fn with_legend(self, legend: &Legend) -> Self {
        if legend.entries.is_empty() {
            return self;
        }
        let (w, _) = legend.size(self.height - 2.0 * self.pad);
        // The box's right margin becomes the gap, the legend and a narrow margin.
        let column = (GAP + w + 16.0 - self.pad).max(0.0);
        Self {
            width: self.width + column,
            legend: self.legend + column,
            ..self
        }
    }

    /// The plot box: `[left, top, right, bottom]` in pixels.
    pub fn plot_box(&self) -> [f64; 4] {
        [
            self.pad,
            self.pad,
            self.width - self.pad - self.legend,
            self.height - self.pad,
        ]
    }

    /// Pixel position of x fraction `fx` and value `v`.
    pub fn at(&self, fx: f64, v: f64) -> (f64, f64) {
        let (lo, hi) = self.y_range;
        let fy = (v - lo) / (hi - lo);
        let [left, top, right, bottom] = self.plot_box();
        (left + fx * (right - left), bottom - fy * (bottom - top))
    }

    /// The frame as an SVG: title, axes, `y_ticks` + 1 evenly spaced labelled grid
    /// lines, axis labels; no x ticks (add them with [`Chart::frame`]).
    pub fn svg(&self, labels: Labels<'_>, y_ticks: usize) -> Svg {
        let (lo, hi) = self.y_range;
        let ticks: Vec<(f64, String)> = (0..=y_ticks)
            .map(|k| {
                let v = lo + (hi - lo) * k as f64 / y_ticks.max(1) as f64;
                (v, crate::tick_label(v, 2))
            })
            .collect();
        self.frame(labels, &[], &ticks)
    }

    /// The frame as an SVG: title, axes, axis labels, the x ticks (x fraction, label)
    /// below the box, the y ticks (value, label) left of it with their grid lines.
    pub fn frame(
        &self,
        labels: Labels<'_>,
        x_ticks: &[(f64, String)],
        y_ticks: &[(f64, String)],
    ) -> Svg {
        let (w, h) = (self.width, self.height);
        let [left, top, right, bottom] = self.plot_box();
        let mut s = Svg::new(w, h);
        let axis = Stroke::new("#333", 1.0);
        s.text((left, 22.0), labels.title, TextStyle::new(14.0));
        for (v, label) in y_ticks {
            let (_, y) = self.at(0.0, *v);
            s.line((left, y), (right, y), Stroke::new("#eee", 1.0))
                .line((left - 3.0, y), (left, y), axis)
                .text(
                    (left - 5.0, y + 3.5),
                    label,
                    TextStyle::new(10.0).anchor(Anchor::End).class(TICK_Y),
                );
        }
        for (fx, label) in x_ticks {
            let (x, _) = self.at(*fx, self.y_range.0);
            s.line((x, bottom), (x, bottom + 3.0), axis).text(
                (x, bottom + 14.0),
                label,
                TextStyle::new(10.0).anchor(Anchor::Middle).class(TICK_X),
            );
        }
        s.line((left, bottom), (right, bottom), axis)
            .line((left, top), (left, bottom), axis)
            .text(
                ((left + right) / 2.0, h - 10.0),
                labels.x,
                TextStyle::new(11.0).anchor(Anchor::Middle),
            )
            .text(
                (14.0, (top + bottom) / 2.0),
                labels.y,
                TextStyle::new(11.0).anchor(Anchor::Middle).rotate(-90.0),
            );
        s
    }

    /// Draws `legend` in the chart's legend column (see [`Chart::with_legend`]), level
    /// with the top of the plot box; returns its box `[left, top, right, bottom]`.
    pub fn legend(&self, s: &mut Svg, legend: &Legend) -> [f64; 4] {
        let [_, top, right, bottom] = self.plot_box();
        legend.draw(s, (right + GAP, top), bottom - top)
    }

    /// The pixel points of a series, finite values only.
    pub fn pixels(&self, series: &Series) -> Vec<(f64, f64)> {
        series
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|&(fx, v)| self.at(fx, v))
            .collect()
    }

    /// A line chart with its legend right of the plot box and the x ticks `x_ticks`
    /// (labels of the first and last x), as SVG. The chart grows wider by the legend.
    pub fn line_chart_svg(
        &self,
        labels: Labels<'_>,
        series: &[Series],
        x_ticks: (&str, &str),
    ) -> String {
        let legend = Legend::new(
            series
                .iter()
                .map(|line| Entry::line(line.name.clone(), &crate::hex(line.colour), 2.0))
                .collect(),
        );
        let chart = self.with_legend(&legend);
        let (lo, hi) = chart.y_range;
        let y_ticks: Vec<(f64, String)> = (0..=4)
            .map(|k| {
                let v = lo + (hi - lo) * f64::from(k) / 4.0;
                (v, crate::tick_label(v, 2))
            })
            .collect();
        let mut s = chart.frame(
            labels,
            &[(0.0, x_ticks.0.to_owned()), (1.0, x_ticks.1.to_owned())],
            &y_ticks,
        );
        for line in series {
            let colour = crate::hex(line.colour);
            s.polyline(&chart.pixels(line), Stroke::new(&colour, 2.0), None);
        }
        chart.legend(&mut s, &legend);
        s.finish()
    }

    /// The same line chart as a PNG (axes, three y ticks, first and last x tick labelled
    /// `x_ticks`, legend in the built-in pixel font).
    pub fn line_chart_png(
        &self,
        labels: Labels<'_>,
        series: &[Series],
        x_ticks: (&str, &str),
    ) -> Result<Vec<u8>, png::EncodingError> {
        let (w, h, pad) = (self.width, self.height, self.pad);
        let mut c = Canvas::new(w as usize, h as usize);
        let grey = [0x88, 0x88, 0x88];
        let ink = [0x22, 0x22, 0x22];
        c.line((pad, h - pad), (w - pad, h - pad), grey, 1);
        c.line((pad, pad), (pad, h - pad), grey, 1);
        let (lo, hi) = self.y_range;
        for q in [0.0, 0.5, 1.0] {
            let v = lo + q * (hi - lo);
            let (_, y) = self.at(0.0, v);
            let label = crate::tick_label(v, 2);
            c.line((pad - 4.0, y), (pad, y), grey, 1);
            c.text(
                (pad as i64) - 6 - Canvas::text_width(&label, 1),
                y as i64 - 3,
                &label,
                ink,
                1,
            );
        }
        for (fx, label) in [(0.0, x_ticks.0), (1.0, x_ticks.1)] {
            let (x, _) = self.at(fx, lo);
            c.line((x, h - pad), (x, h - pad + 4.0), grey, 1);
            c.text(x as i64 - 3, (h - pad) as i64 + 8, label, ink, 1);
        }
        c.text(
            (w / 2.0) as i64 - Canvas::text_width(labels.x, 2) / 2,
            (h - pad) as i64 + 24,
            labels.x,
            ink,
            2,
        );
        for (i, line) in series.iter().enumerate() {
            let pts = self.pixels(line);
            for pair in pts.windows(2) {
                c.line(pair[0], pair[1], line.colour, 2);
            }
            for p in &pts {
                c.line(*p, *p, line.colour, 5);
            }
            c.text(pad as i64 + 160 * i as i64, 16, &line.name, line.colour, 2);
        }
        c.png()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(values: &[f64]) -> Series {
        let n = (values.len().max(2) - 1) as f64;
        Series {
            name: "s".into(),
            colour: [1, 2, 3],
            points: values
                .iter()
                .enumerate()
                .map(|(k, v)| (k as f64 / n, *v))
                .collect(),
        }
    }

    #[test]
    fn the_box_maps_its_range_onto_the_inner_pixels() {
        let chart = Chart::fitting(100.0, 60.0, 10.0, &[series(&[2.0, f64::NAN, 4.0])]);
        assert_eq!(chart.y_range, (2.0, 4.0));
        assert_eq!(chart.at(0.0, 2.0), (10.0, 50.0));
        assert_eq!(chart.at(1.0, 4.0), (90.0, 10.0));
        assert_eq!(chart.pixels(&series(&[2.0, f64::NAN, 4.0])).len(), 2);
        // A flat series still gets a range to draw in.
        assert_eq!(
            Chart::fitting(1.0, 1.0, 0.0, &[series(&[3.0, 3.0])]).y_range,
            (0.0, 1.0)
        );
    }

    #[test]
    fn a_line_chart_renders_as_svg_and_png() {
        let chart = Chart::fitting(200.0, 120.0, 30.0, &[series(&[1.0, 0.5, 0.25])]);
        let labels = Labels {
            title: "t",
            x: "epoch",
            y: "loss",
        };
        let svg = chart.line_chart_svg(labels, &[series(&[1.0, 0.5, 0.25])], ("1", "3"));
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert_eq!(
            crate::inspect::tick_labels(&svg, crate::inspect::Axis::X).len(),
            2
        );
        assert_eq!(
            crate::inspect::tick_labels(&svg, crate::inspect::Axis::Y).len(),
            5
        );
        assert_eq!(crate::inspect::legend_overlaps(&svg), Vec::<String>::new());
        let png = chart
            .line_chart_png(labels, &[series(&[1.0, 0.5, 0.25])], ("1", "3"))
            .unwrap_or_default();
        assert_eq!(&png[1..4], b"PNG");
    }
}
