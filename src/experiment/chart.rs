//! A tiny vector scene (rectangles, lines, polylines, text, images) that the report's figures are
//! drawn into once and rendered twice: as SVG text here, as PNG pixels by [`super::raster`].

use std::fmt::Write as _;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub const BLACK: Rgb = Rgb(0, 0, 0);
    pub const WHITE: Rgb = Rgb(255, 255, 255);
    pub const GREY: Rgb = Rgb(120, 120, 120);
    pub const LIGHT_GREY: Rgb = Rgb(225, 225, 225);

    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// Colours for series, in order (a colour-blind-safe palette after Okabe and Ito).
pub const PALETTE: [Rgb; 8] = [
    Rgb(0, 114, 178),
    Rgb(213, 94, 0),
    Rgb(0, 158, 115),
    Rgb(204, 121, 167),
    Rgb(230, 159, 0),
    Rgb(86, 180, 233),
    Rgb(120, 60, 20),
    Rgb(0, 0, 0),
];

/// Horizontal placement of text relative to its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// An RGB raster placed in a scene (e.g. a map under trajectories); SVG refers to it by `href`.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub width: u32,
    pub height: u32,
    /// Top row first.
    pub rgb: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        fill: Rgb,
    },
    Line {
        x1: f64,
        y1: f64,
        x2: f64,
        y2: f64,
        color: Rgb,
        width: f64,
    },
    Polyline {
        points: Vec<(f64, f64)>,
        color: Rgb,
        width: f64,
    },
    Circle {
        cx: f64,
        cy: f64,
        r: f64,
        fill: Rgb,
    },
    /// `y` is the baseline; `vertical` text reads bottom to top, `(x, y)` then being the anchor
    /// point on its baseline.
    Text {
        x: f64,
        y: f64,
        text: String,
        size: f64,
        anchor: Anchor,
        color: Rgb,
        vertical: bool,
    },
    Image {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        href: String,
        raster: Arc<Raster>,
    },
}

/// A figure: a white canvas of `width` × `height` pixels (y down) and what is drawn on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub width: u32,
    pub height: u32,
    pub shapes: Vec<Shape>,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

impl Scene {
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, shapes: Vec::new() }
    }

    pub fn text(&mut self, x: f64, y: f64, text: impl Into<String>, size: f64, anchor: Anchor) {
        let text = text.into();
        self.shapes.push(Shape::Text { x, y, text, size, anchor, color: Rgb::BLACK, vertical: false });
    }

    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), color: Rgb, width: f64) {
        self.shapes.push(Shape::Line { x1, y1, x2, y2, color, width });
    }

    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: Rgb) {
        self.shapes.push(Shape::Rect { x, y, w, h, fill });
    }

    /// The scene as an SVG document.
    pub fn to_svg(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif">"#,
            w = self.width,
            h = self.height
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        for shape in &self.shapes {
            match shape {
                Shape::Rect { x, y, w, h, fill } => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{}"/>"#,
                        fill.hex()
                    );
                }
                Shape::Line { x1, y1, x2, y2, color, width } => {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{}" stroke-width="{width}"/>"#,
                        color.hex()
                    );
                }
                Shape::Polyline { points, color, width } => {
                    let pts: Vec<String> = points.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                    let _ = writeln!(
                        s,
                        r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="{width}" stroke-linejoin="round"/>"#,
                        pts.join(" "),
                        color.hex()
                    );
                }
                Shape::Circle { cx, cy, r, fill } => {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="{r:.1}" fill="{}"/>"#,
                        fill.hex()
                    );
                }
                Shape::Text { x, y, text, size, anchor, color, vertical } => {
                    let anchor = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let rotate = if *vertical {
                        format!(r#" transform="rotate(-90 {x:.1} {y:.1})""#)
                    } else {
                        String::new()
                    };
                    let _ = writeln!(
                        s,
                        r#"<text x="{x:.1}" y="{y:.1}" font-size="{size}" text-anchor="{anchor}" fill="{}"{rotate}>{}</text>"#,
                        color.hex(),
                        escape(text)
                    );
                }
                Shape::Image { x, y, w, h, href, .. } => {
                    let _ = writeln!(
                        s,
                        r#"<image x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" href="{}" preserveAspectRatio="none" style="image-rendering:pixelated"/>"#,
                        escape(href)
                    );
                }
            }
        }
        s.push_str("</svg>\n");
        s
    }
}

/// Tick values for an axis from 0 to at least `max`: a step of 1, 2 or 5 times a power of ten
/// giving about `target` intervals. Returns `(step, ticks)`.
pub fn nice_ticks(max: f64, target: usize) -> (f64, Vec<f64>) {
    let max = if max.is_finite() && max > 0.0 { max } else { 1.0 };
    let raw = max / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let n = (max / step).ceil() as usize;
    (step, (0..=n).map(|i| i as f64 * step).collect())
}

/// A tick label: as few decimals as the step needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let (step, ticks) = nice_ticks(347.0, 5);
        assert_eq!(step, 100.0);
        assert_eq!(ticks, vec![0.0, 100.0, 200.0, 300.0, 400.0]);
        let (step, ticks) = nice_ticks(1.0, 5);
        assert_eq!(step, 0.2);
        assert_eq!(ticks.len(), 6);
        assert_eq!(tick_label(0.4, 0.2), "0.4");
    }

    #[test]
    fn svg_escapes_text() {
        let mut s = Scene::new(10, 10);
        s.text(1.0, 1.0, "a<b & c", 10.0, Anchor::Start);
        assert!(s.to_svg().contains("a&lt;b &amp; c"));
    }
}
