//! Pictures of a segmentation (like Holz et al. 2010, Fig. 6): PNG bytes, top image row = the
//! largest grid `y`.

use super::Segmentation;

/// Why a segmentation picture could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("cannot render a {width} x {height} segmentation from {cells} cells")]
    Size { width: usize, height: usize, cells: usize },
    #[error(transparent)]
    Png(#[from] png::EncodingError),
}

/// Non-free cells in the segment picture.
const BACKGROUND: [u8; 3] = [40, 40, 40];
const FREE: [u8; 3] = [255, 255, 255];
const OBSTACLE: [u8; 3] = [0, 0, 0];
const SKELETON: [u8; 3] = [30, 80, 230];
const CRITICAL: [u8; 3] = [230, 20, 20];

/// A distinct, saturated colour for segment `label` (golden-ratio hue steps).
pub fn segment_colour(label: u32) -> [u8; 3] {
    let hue = (label as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = if label.is_multiple_of(2) { (0.55, 0.95) } else { (0.75, 0.85) };
    let c = v * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let to = |u: f64| ((u + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [to(r), to(g), to(b)]
}

fn encode(width: usize, height: usize, rgb: &[u8]) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
    }
    Ok(out)
}

/// Grid order → image order (top row first) RGB buffer.
fn image_from(width: usize, height: usize, colour: impl Fn(usize) -> [u8; 3]) -> Vec<u8> {
    let mut rgb = vec![0u8; width * height * 3];
    for y in 0..height {
        let row = height - 1 - y;
        for x in 0..width {
            let o = (row * width + x) * 3;
            rgb[o..o + 3].copy_from_slice(&colour(y * width + x));
        }
    }
    rgb
}

/// Each segment in its own colour, non-free cells dark grey (like Fig. 6(c)).
pub fn render_segments_png(seg: &Segmentation) -> Result<Vec<u8>, RenderError> {
    check(seg, seg.labels.len())?;
    let rgb = image_from(seg.width, seg.height, |i| match seg.labels[i] {
        0 => BACKGROUND,
        l => segment_colour(l),
    });
    Ok(encode(seg.width, seg.height, &rgb)?)
}

/// The Voronoi diagram and its critical points (like Fig. 6(a)): free white, obstacles black,
/// skeleton blue, critical lines and critical points (discs) red.
pub fn render_voronoi_png(seg: &Segmentation, free: &[bool]) -> Result<Vec<u8>, RenderError> {
    check(seg, free.len())?;
    let (w, h) = (seg.width, seg.height);
    let mut colour: Vec<[u8; 3]> = free.iter().map(|&f| if f { FREE } else { OBSTACLE }).collect();
    for &i in &seg.skeleton {
        if let Some(c) = colour.get_mut(i as usize) {
            *c = SKELETON;
        }
    }
    let r = ((w.max(h) as f64 / 250.0).round() as i64).clamp(2, 8);
    for (k, &c) in seg.critical_points.iter().enumerate() {
        let (cx, cy) = ((c as usize % w) as i64, (c as usize / w) as i64);
        if let Some(ends) = seg.critical_lines.get(k) {
            for &e in ends {
                let mut mark = |x: i64, y: i64| {
                    if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                        colour[y as usize * w + x as usize] = CRITICAL;
                    }
                };
                let (ex, ey) = ((e as usize % w) as i64, (e as usize / w) as i64);
                let steps = (ex - cx).abs().max((ey - cy).abs()).max(1);
                for t in 0..=steps {
                    mark(cx + (ex - cx) * t / steps, cy + (ey - cy) * t / steps);
                }
            }
        }
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (cx + dx, cy + dy);
                if dx * dx + dy * dy <= r * r && x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                    colour[y as usize * w + x as usize] = CRITICAL;
                }
            }
        }
    }
    let rgb = image_from(w, h, |i| colour[i]);
    Ok(encode(w, h, &rgb)?)
}

fn check(seg: &Segmentation, len: usize) -> Result<(), RenderError> {
    if seg.width == 0 || seg.height == 0 || len != seg.width * seg.height || seg.labels.len() != len {
        return Err(RenderError::Size { width: seg.width, height: seg.height, cells: len });
    }
    Ok(())
}
