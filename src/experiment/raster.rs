//! Renders a [`Scene`] into pixels and PNG bytes (text in the built-in bitmap font).

use super::bitmap_font::{ADVANCE, GLYPH_H, glyph};
use super::chart::{Anchor, Raster, Rgb, Scene, Shape};

struct Canvas {
    w: i64,
    h: i64,
    rgb: Vec<u8>,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && x < self.w && y < self.h {
            let i = ((y * self.w + x) * 3) as usize;
            self.rgb[i..i + 3].copy_from_slice(&[c.0, c.1, c.2]);
        }
    }

    fn fill(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let (xa, xb) = (x0.min(x1).round() as i64, x0.max(x1).round() as i64);
        let (ya, yb) = (y0.min(y1).round() as i64, y0.max(y1).round() as i64);
        for y in ya.max(0)..yb.min(self.h) {
            for x in xa.max(0)..xb.min(self.w) {
                self.put(x, y, c);
            }
        }
    }

    fn stamp(&mut self, x: i64, y: i64, width: f64, c: Rgb) {
        let r = ((width - 1.0) / 2.0).max(0.0);
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if ((dx * dx + dy * dy) as f64) <= r * r + 0.25 {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), c: Rgb, width: f64) {
        let from = (x1.round() as i64, y1.round() as i64);
        let to = (x2.round() as i64, y2.round() as i64);
        let mut cells = Vec::new();
        crate::grid::for_each_cell_on_line(from, to, |x, y| cells.push((x, y)));
        for (x, y) in cells {
            self.stamp(x, y, width, c);
        }
    }

    fn text(&mut self, (x, y): (f64, f64), text: &str, size: f64, anchor: Anchor, c: Rgb, vertical: bool) {
        let scale = if size >= 11.0 { 2 } else { 1 } as i64;
        let n = text.chars().count() as i64;
        let width = (n * ADVANCE as i64 - 1).max(0) * scale;
        let shift = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => width / 2,
            Anchor::End => width,
        };
        let (x0, y0) = (x.round() as i64, y.round() as i64);
        for (i, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            for (gy, row) in g.iter().enumerate() {
                for (gx, on) in row.iter().enumerate() {
                    if !on {
                        continue;
                    }
                    // Along the text (u) and down from the glyph's top (v), in canvas pixels.
                    let u = (i * ADVANCE + gx) as i64 * scale - shift;
                    let v = gy as i64 * scale - GLYPH_H as i64 * scale;
                    for sy in 0..scale {
                        for sx in 0..scale {
                            if vertical {
                                self.put(x0 + v + sy, y0 - u - sx, c);
                            } else {
                                self.put(x0 + u + sx, y0 + v + sy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    fn image(&mut self, x: f64, y: f64, w: f64, h: f64, r: &Raster) {
        if r.width == 0 || r.height == 0 || w <= 0.0 || h <= 0.0 {
            return;
        }
        let (xa, ya) = (x.round() as i64, y.round() as i64);
        let (wi, hi) = (w.round() as i64, h.round() as i64);
        for py in 0..hi {
            let sy = ((py as f64 + 0.5) / h * r.height as f64) as usize;
            for px in 0..wi {
                let sx = ((px as f64 + 0.5) / w * r.width as f64) as usize;
                let i = (sy.min(r.height as usize - 1) * r.width as usize + sx.min(r.width as usize - 1)) * 3;
                self.put(xa + px, ya + py, Rgb(r.rgb[i], r.rgb[i + 1], r.rgb[i + 2]));
            }
        }
    }
}

/// The scene's pixels, top row first, RGB.
pub fn rasterize(scene: &Scene) -> Raster {
    let (w, h) = (scene.width as i64, scene.height as i64);
    let mut c = Canvas { w, h, rgb: vec![255; (w * h * 3) as usize] };
    for shape in &scene.shapes {
        match shape {
            Shape::Rect { x, y, w, h, fill } => c.fill(*x, *y, x + w, y + h, *fill),
            Shape::Line { x1, y1, x2, y2, color, width } => c.line((*x1, *y1), (*x2, *y2), *color, *width),
            Shape::Polyline { points, color, width } => {
                for pair in points.windows(2) {
                    c.line(pair[0], pair[1], *color, *width);
                }
            }
            Shape::Circle { cx, cy, r, fill } => {
                c.stamp(cx.round() as i64, cy.round() as i64, 2.0 * r + 1.0, *fill)
            }
            Shape::Text { x, y, text, size, anchor, color, vertical } => {
                c.text((*x, *y), text, *size, *anchor, *color, *vertical)
            }
            Shape::Image { x, y, w, h, raster, .. } => c.image(*x, *y, *w, *h, raster),
        }
    }
    Raster { width: scene.width, height: scene.height, rgb: c.rgb }
}

/// PNG bytes (8-bit RGB) of `raster`.
pub fn encode_png(raster: &Raster) -> Result<Vec<u8>, String> {
    crate::output::MapImage { width: raster.width, height: raster.height, rgb: raster.rgb.clone() }
        .encode_png()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_rects_lines_and_text() {
        let mut s = Scene::new(40, 20);
        s.rect(0.0, 0.0, 10.0, 10.0, Rgb::BLACK);
        s.line((0.0, 15.0), (39.0, 15.0), Rgb(255, 0, 0), 1.0);
        s.text(20.0, 9.0, "1", 10.0, Anchor::Start);
        let r = rasterize(&s);
        let px = |x: usize, y: usize| &r.rgb[(y * 40 + x) * 3..(y * 40 + x) * 3 + 3];
        assert_eq!(px(5, 5), &[0, 0, 0]);
        assert_eq!(px(5, 12), &[255, 255, 255]);
        assert_eq!(px(30, 15), &[255, 0, 0]);
        // '1' has its top stem pixel at column 2 of row 0: (22, 2).
        assert_eq!(px(22, 2), &[0, 0, 0]);
        assert!(encode_png(&r).unwrap().starts_with(b"\x89PNG"));
    }
}
