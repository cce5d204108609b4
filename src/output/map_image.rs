//! [`render_map`]: a trial's map as a [`MapImage`] (`map.png`) like Holz et al. 2010, Figs. 1 and 5:
//! reflection probability in grey levels, the true trajectory with its start and end, and the goals.

use crate::evaluation::TrajectoryRow;
use crate::geometry::WorldPoint;
use crate::grid::{GridGeometry, ReflectionGrid};
use crate::message::Goal;

/// An RGB image, top row first.
pub struct MapImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

const TRAJECTORY: [u8; 3] = [220, 30, 30];
const START: [u8; 3] = [20, 160, 40];
const END: [u8; 3] = [30, 60, 220];
const GOAL: [u8; 3] = [240, 150, 0];

impl MapImage {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = (y as usize * self.width as usize + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn disc(&mut self, cx: i64, cy: i64, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }

    fn line(&mut self, from: (i64, i64), to: (i64, i64), c: [u8; 3]) {
        crate::grid::for_each_cell_on_line(from, to, |x, y| self.put(x, y, c));
    }

    /// PNG bytes (8-bit RGB).
    pub fn encode_png(&self) -> Result<Vec<u8>, png::EncodingError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.rgb)?;
        }
        Ok(out)
    }
}

/// Pixels per map cell, so that the longer side is about 800 px.
fn scale_for(g: &GridGeometry) -> u32 {
    (800 / g.width.max(g.height).max(1)).clamp(1, 8)
}

/// The map like the paper's Figures 1 and 5: unknown grey, known cells shaded by reflection
/// probability (white free, black occupied), the true trajectory in red, start green, end blue,
/// goals orange.
pub fn render_map(map: &ReflectionGrid, trajectory: &[TrajectoryRow], goals: &[Goal]) -> MapImage {
    let g = *map.geometry();
    let s = scale_for(&g);
    let (w, h) = (g.width * s, g.height * s);
    let mut img = MapImage { width: w, height: h, rgb: vec![0; w as usize * h as usize * 3] };
    for py in 0..h {
        let cy = g.height - 1 - py / s;
        for px in 0..w {
            let flat = cy as usize * g.width as usize + (px / s) as usize;
            let v = if map.is_unknown(flat) {
                190
            } else {
                (255.0 * (1.0 - map.probability(flat))).round() as u8
            };
            let i = (py as usize * w as usize + px as usize) * 3;
            img.rgb[i..i + 3].copy_from_slice(&[v, v, v]);
        }
    }
    let to_px = |p: WorldPoint| -> (i64, i64) {
        let x = (p.x_m - g.origin.x_m) / g.resolution_m * s as f64;
        let y = (p.y_m - g.origin.y_m) / g.resolution_m * s as f64;
        (x.floor() as i64, h as i64 - 1 - y.floor() as i64)
    };
    for goal in goals {
        let (x, y) = to_px(goal.goal_in_map);
        img.disc(x, y, s as i64, GOAL);
    }
    for pair in trajectory.windows(2) {
        img.line(
            to_px(pair[0].true_pose_in_world.position()),
            to_px(pair[1].true_pose_in_world.position()),
            TRAJECTORY,
        );
    }
    if let (Some(first), Some(last)) = (trajectory.first(), trajectory.last()) {
        let (x, y) = to_px(first.true_pose_in_world.position());
        img.disc(x, y, 3 * s as i64, START);
        let (x, y) = to_px(last.true_pose_in_world.position());
        img.disc(x, y, 2 * s as i64, END);
    }
    img
}
