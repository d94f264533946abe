//! Legends: a boxed column of entries (a line or dot sample in the series' colour, then
//! its label) drawn right of a chart's plot box, never over its data.

use crate::svg::{Stroke, Svg, TextStyle};

/// How an entry's sample is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    /// A short line of this width, dashed when `dash` is given.
    Line {
        width: f64,
        dash: Option<&'static str>,
    },
    /// A filled dot.
    Dot,
    /// A line with a dot on it (a series drawn as both).
    LineDot { width: f64 },
}

/// One entry: its label, colour and sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub label: String,
    pub colour: String,
    pub mark: Mark,
}

impl Entry {
    pub fn line(label: impl Into<String>, colour: &str, width: f64) -> Self {
        Self {
            label: label.into(),
            colour: colour.to_owned(),
            mark: Mark::Line { width, dash: None },
        }
    }

    pub fn dot(label: impl Into<String>, colour: &str) -> Self {
        Self {
            label: label.into(),
            colour: colour.to_owned(),
            mark: Mark::Dot,
        }
    }

    pub fn mark(self, mark: Mark) -> Self {
        Self { mark, ..self }
    }
}

/// A legend: an optional heading, then its entries in order, in as many columns as the
/// height it is given needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Legend {
    pub title: Option<String>,
    pub entries: Vec<Entry>,
}

/// The class of a legend's group in the SVG (`inspect` finds legends by it).
pub const LEGEND_CLASS: &str = "plot-legend";

/// Gap between the plot box and the legend, px.
pub const GAP: f64 = 14.0;
const ROW: f64 = 14.0;
const INSET: f64 = 6.0;
const SAMPLE: f64 = 18.0;
const FONT: f64 = 11.0;

/// The width of `text` at `size` px in the viewer's sans-serif font, estimated at 0.58 em
/// a character (above the average of lower-case text, a little under digits').
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * 0.58 * size
}

impl Legend {
    pub fn new(entries: Vec<Entry>) -> Self {
        Self {
            title: None,
            entries,
        }
    }

    pub fn titled(title: impl Into<String>, entries: Vec<Entry>) -> Self {
        Self {
            title: Some(title.into()),
            entries,
        }
    }

    fn column_width(&self) -> f64 {
        let widest = self
            .entries
            .iter()
            .map(|e| SAMPLE + 6.0 + text_width(&e.label, FONT))
            .fold(0.0, f64::max);
        let title = self.title.as_deref().map_or(0.0, |t| text_width(t, FONT));
        widest.max(title) + 2.0 * INSET
    }

    fn heading(&self) -> f64 {
        if self.title.is_some() { ROW } else { 0.0 }
    }

    /// Entries per column when the legend may be `height` px tall (at least one).
    fn rows(&self, height: f64) -> usize {
        let fit = ((height - 2.0 * INSET - self.heading()) / ROW)
            .floor()
            .max(1.0) as usize;
        fit.min(self.entries.len()).max(1)
    }

    /// (width, height) of the legend when it may be `height` px tall.
    pub fn size(&self, height: f64) -> (f64, f64) {
        let rows = self.rows(height);
        let columns = self.entries.len().div_ceil(rows).max(1);
        (
            self.column_width() * columns as f64,
            2.0 * INSET + self.heading() + ROW * rows as f64,
        )
    }

    /// Draws the legend with its top-left corner at `(x, y)`, at most `height` px tall,
    /// as a group of class [`LEGEND_CLASS`]; returns its box (left, top, right, bottom).
    pub fn draw(&self, s: &mut Svg, (x, y): (f64, f64), height: f64) -> [f64; 4] {
        if self.entries.is_empty() {
            return [x, y, x, y];
        }
        let (w, h) = self.size(height);
        let rows = self.rows(height);
        let column = self.column_width();
        s.open_group(LEGEND_CLASS)
            .rect((x, y), (w, h), "white", Some("#ccc"));
        if let Some(title) = &self.title {
            s.text(
                (x + INSET, y + INSET + ROW - 3.0),
                title,
                TextStyle::new(FONT).fill("#333"),
            );
        }
        for (k, e) in self.entries.iter().enumerate() {
            let left = x + INSET + column * (k / rows) as f64;
            let mid = y + INSET + self.heading() + ROW * (k % rows) as f64 + ROW / 2.0;
            let (a, b) = ((left, mid), (left + SAMPLE, mid));
            match e.mark {
                Mark::Line { width, dash } => {
                    let stroke = Stroke::new(&e.colour, width);
                    s.line(a, b, dash.map_or(stroke, |d| stroke.dash(d)));
                }
                Mark::Dot => {
                    s.circle((left + SAMPLE / 2.0, mid), 3.5, &e.colour, None);
                }
                Mark::LineDot { width } => {
                    s.line(a, b, Stroke::new(&e.colour, width)).circle(
                        (left + SAMPLE / 2.0, mid),
                        3.0,
                        &e.colour,
                        None,
                    );
                }
            }
            s.text(
                (left + SAMPLE + 6.0, mid + 4.0),
                &e.label,
                TextStyle::new(FONT),
            );
        }
        s.close_group();
        [x, y, x + w, y + h]
    }
}
