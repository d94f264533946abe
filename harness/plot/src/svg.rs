//! The one SVG writer: a document is a string of elements; every text is escaped here.

use std::fmt::Write;

/// Text escaped for SVG and HTML character data and attribute values (either quote).
/// The one escape of every page and figure the project writes.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// Where a text's x coordinate sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Anchor {
    #[default]
    Start,
    Middle,
    End,
}

impl Anchor {
    fn attribute(self) -> &'static str {
        match self {
            Anchor::Start => "",
            Anchor::Middle => r#" text-anchor="middle""#,
            Anchor::End => r#" text-anchor="end""#,
        }
    }
}

/// Size, colour, anchor and rotation of a text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextStyle<'a> {
    pub size: f64,
    pub fill: &'a str,
    pub anchor: Anchor,
    /// Degrees, about the text's own position.
    pub rotate: Option<f64>,
    /// The element's `class` (what a text is, for tests and page styles: `plot-tick-x`).
    pub class: Option<&'a str>,
}

impl<'a> TextStyle<'a> {
    pub const fn new(size: f64) -> Self {
        Self {
            size,
            fill: "black",
            anchor: Anchor::Start,
            rotate: None,
            class: None,
        }
    }

    pub const fn fill(self, fill: &'a str) -> Self {
        Self { fill, ..self }
    }

    pub const fn anchor(self, anchor: Anchor) -> Self {
        Self { anchor, ..self }
    }

    pub const fn rotate(self, degrees: f64) -> Self {
        Self {
            rotate: Some(degrees),
            ..self
        }
    }

    pub const fn class(self, class: &'a str) -> Self {
        Self {
            class: Some(class),
            ..self
        }
    }
}

/// How a line or outline is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke<'a> {
    pub colour: &'a str,
    pub width: f64,
    pub opacity: Option<f64>,
    pub dash: Option<&'a str>,
    pub round_caps: bool,
}

impl<'a> Stroke<'a> {
    pub const fn new(colour: &'a str, width: f64) -> Self {
        Self {
            colour,
            width,
            opacity: None,
            dash: None,
            round_caps: false,
        }
    }

    pub const fn opacity(self, opacity: f64) -> Self {
        Self {
            opacity: Some(opacity),
            ..self
        }
    }

    pub const fn dash(self, dash: &'a str) -> Self {
        Self {
            dash: Some(dash),
            ..self
        }
    }

    pub const fn round_caps(self) -> Self {
        Self {
            round_caps: true,
            ..self
        }
    }

    fn attributes(&self) -> String {
        let mut s = format!(
            r#" stroke="{}" stroke-width="{:.2}""#,
            self.colour, self.width
        );
        if let Some(o) = self.opacity {
            let _ = write!(s, r#" opacity="{o}""#);
        }
        if let Some(d) = self.dash {
            let _ = write!(s, r#" stroke-dasharray="{d}""#);
        }
        if self.round_caps {
            s.push_str(r#" stroke-linecap="round""#);
        }
        s
    }
}

/// An SVG document of `width` × `height` pixels on a white background.
#[derive(Debug, Clone)]
pub struct Svg {
    out: String,
}

impl Svg {
    pub fn new(width: f64, height: f64) -> Self {
        Self {
            out: format!(
                r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>"#
            ) + "\n",
        }
    }

    /// A text at (x, y) (its baseline), escaped.
    pub fn text(&mut self, (x, y): (f64, f64), text: &str, style: TextStyle<'_>) -> &mut Self {
        let rotate = style
            .rotate
            .map(|d| format!(r#" transform="rotate({d} {x:.1} {y:.1})""#))
            .unwrap_or_default();
        let fill = if style.fill == "black" {
            String::new()
        } else {
            format!(r#" fill="{}""#, style.fill)
        };
        let class = style
            .class
            .map(|c| format!(r#" class="{}""#, escape(c)))
            .unwrap_or_default();
        let _ = writeln!(
            self.out,
            r#"<text x="{x:.1}" y="{y:.1}" font-size="{}"{fill}{}{rotate}{class}>{}</text>"#,
            style.size,
            style.anchor.attribute(),
            escape(text)
        );
        self
    }

    /// Opens a group of class `class`; [`Svg::close_group`] ends it.
    pub fn open_group(&mut self, class: &str) -> &mut Self {
        let _ = writeln!(self.out, r#"<g class="{}">"#, escape(class));
        self
    }

    pub fn close_group(&mut self) -> &mut Self {
        self.out.push_str("</g>\n");
        self
    }

    pub fn line(
        &mut self,
        (x1, y1): (f64, f64),
        (x2, y2): (f64, f64),
        stroke: Stroke<'_>,
    ) -> &mut Self {
        let _ = writeln!(
            self.out,
            r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}"{}/>"#,
            stroke.attributes()
        );
        self
    }

    /// An open polyline; `title` becomes its tooltip. Nothing for fewer than one point.
    pub fn polyline(
        &mut self,
        points: &[(f64, f64)],
        stroke: Stroke<'_>,
        title: Option<&str>,
    ) -> &mut Self {
        if points.is_empty() {
            return self;
        }
        let pts: Vec<String> = points
            .iter()
            .map(|(x, y)| format!("{x:.1},{y:.1}"))
            .collect();
        let _ = write!(
            self.out,
            r#"<polyline points="{}" fill="none"{}"#,
            pts.join(" "),
            stroke.attributes()
        );
        self.close_with_title("polyline", title);
        self
    }

    /// A filled circle; `title` becomes its tooltip.
    pub fn circle(
        &mut self,
        (x, y): (f64, f64),
        r: f64,
        fill: &str,
        title: Option<&str>,
    ) -> &mut Self {
        let _ = write!(
            self.out,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{fill}""#
        );
        self.close_with_title("circle", title);
        self
    }

    /// A filled rectangle with top-left (x, y), outlined when `outline` is given.
    pub fn rect(
        &mut self,
        (x, y): (f64, f64),
        (w, h): (f64, f64),
        fill: &str,
        outline: Option<&str>,
    ) -> &mut Self {
        let outline = outline
            .map(|c| format!(r#" stroke="{c}""#))
            .unwrap_or_default();
        let _ = writeln!(
            self.out,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{fill}"{outline}/>"#
        );
        self
    }

    fn close_with_title(&mut self, element: &str, title: Option<&str>) {
        match title {
            Some(t) => {
                let _ = writeln!(self.out, "><title>{}</title></{element}>", escape(t));
            }
            None => self.out.push_str("/>\n"),
        }
    }

    /// The finished document.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_the_document_closed() {
        let mut svg = Svg::new(10.0, 10.0);
        svg.text(
            (1.0, 2.0),
            "a<b & \"c\"",
            TextStyle::new(9.0).anchor(Anchor::End),
        );
        svg.polyline(
            &[(0.0, 0.0), (1.0, 1.0)],
            Stroke::new("#333", 1.0),
            Some("p<1>"),
        );
        let s = svg.finish();
        assert!(
            s.contains(r#"text-anchor="end">a&lt;b &amp; &quot;c&quot;</text>"#),
            "{s}"
        );
        assert!(s.contains("<title>p&lt;1&gt;</title></polyline>"), "{s}");
        assert!(s.starts_with("<svg") && s.ends_with("</svg>\n"));
        assert_eq!(s.matches('<').count(), s.matches('>').count());
    }

    #[test]
    fn an_empty_polyline_draws_nothing() {
        let mut svg = Svg::new(1.0, 1.0);
        svg.polyline(&[], Stroke::new("red", 1.0), None);
        assert!(!svg.finish().contains("polyline"));
    }
}
