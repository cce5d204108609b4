//! Ground-truth ray casting for the simulated laser: a tight grid DDA on the world's free mask
//! ([`World::cast_ray`]) and, for comparison, the same query with parry ([`ParryRaycaster`]).

use super::collision::ObstacleGeometry;
use super::occupancy::World;
use crate::geometry::WorldPoint;

/// Cells whose chessboard distance to the nearest obstacle is at least this are skipped by a
/// jump instead of being stepped through.
const JUMP_MIN_DISTANCE_CELLS: u8 = 4;

impl World {
    /// Casts a ray from `origin` in direction `angle_rad` (world frame, counter-clockwise from
    /// +x) and returns the distance in metres to the point where it enters the first non-free
    /// cell, or `None` if that is farther than `range_max_m`. Cells are squares, so the hit point
    /// lies exactly on a cell boundary. An origin in an obstacle (or outside the image, or not
    /// finite) gives `Some(0.0)`; a non-finite angle gives `None`.
    ///
    /// A DDA (Amanatides & Woo) with empty-space skipping: in a cell whose chessboard distance to
    /// the nearest obstacle is `d` cells, every point within `(d − 1)` cell sizes is free, so the
    /// ray jumps that far and restarts the DDA there; near obstacles it steps cell by cell. The
    /// distance map has a one-cell obstacle border, so the loop steps flat indices with no
    /// bounds logic and no allocation. Where the ray passes exactly through a cell corner it
    /// steps in `x` first.
    pub fn cast_ray(&self, origin: WorldPoint, angle_rad: f64, range_max_m: f64) -> Option<f64> {
        let (sin, cos) = if angle_rad.is_finite() { angle_rad.sin_cos() } else { (0.0, 0.0) };
        self.cast_ray_dir(origin, cos, sin, range_max_m)
    }

    /// [`World::cast_ray`] with the direction given as a vector `(dir_x, dir_y)` (e.g. the
    /// cosine and sine of the beam angle, saving the trigonometry when a scan rotates its beams
    /// incrementally); it is normalised unless already of unit length. A zero or non-finite
    /// direction gives `None` (or `Some(0.0)` from inside an obstacle).
    pub fn cast_ray_dir(&self, origin: WorldPoint, dir_x: f64, dir_y: f64, range_max_m: f64) -> Option<f64> {
        let g = self.geometry();
        let res = g.resolution_m;
        let inv_res = 1.0 / res;
        let (w, h) = (f64::from(g.width), f64::from(g.height));
        let stride = g.width as usize + 2;
        let map = self.ray_map();
        // Cell coordinates and padded flat index of a point relative to the grid origin.
        // Truncation is floor here (non-negative); the comparisons are false for NaN.
        let locate = |x: f64, y: f64| {
            let (fx, fy) = (x * inv_res, y * inv_res);
            (fx >= 0.0 && fy >= 0.0 && fx < w && fy < h).then(|| {
                let (cx, cy) = (fx as usize, fy as usize);
                (cx as f64, cy as f64, (cy + 1) * stride + cx + 1)
            })
        };
        let lx = origin.x_m - g.origin.x_m;
        let ly = origin.y_m - g.origin.y_m;
        let Some((mut cx, mut cy, mut idx)) = locate(lx, ly) else {
            return Some(0.0);
        };
        if map[idx] == 0 {
            return Some(0.0);
        }
        let (mut cos, mut sin) = (dir_x, dir_y);
        let norm2 = cos * cos + sin * sin;
        if (norm2 - 1.0).abs() > 1e-12 {
            if !(norm2 > 0.0 && norm2.is_finite()) {
                return None;
            }
            let norm = norm2.sqrt();
            (cos, sin) = (cos / norm, sin / norm);
        }
        let x_axis = Axis::new(cos, res, 1);
        let y_axis = Axis::new(sin, res, stride as isize);
        let (mut px, mut py) = (lx, ly);
        let mut t = 0.0;
        loop {
            // At parameter `t`, point (px, py) in free cell (cx, cy) with padded index `idx`.
            let d = map[idx];
            if d == 0 {
                return Some(t);
            }
            if d < JUMP_MIN_DISTANCE_CELLS {
                let mut t_x = t + x_axis.first_crossing_m(px, cx, res);
                let mut t_y = t + y_axis.first_crossing_m(py, cy, res);
                // The border is an obstacle and every step moves one cell, so this stays inside
                // `map`. Branch-free selects: the x/y choice is unpredictable.
                loop {
                    let take_x = t_x <= t_y;
                    let t_enter = if take_x { t_x } else { t_y };
                    if t_enter > range_max_m {
                        return None;
                    }
                    idx = idx.wrapping_add_signed(if take_x { x_axis.step } else { y_axis.step });
                    t_x += if take_x { x_axis.dt_m } else { 0.0 };
                    t_y += if take_x { 0.0 } else { y_axis.dt_m };
                    let d = map[idx];
                    // One compare for "obstacle or far from obstacles".
                    if d.wrapping_sub(1) >= JUMP_MIN_DISTANCE_CELLS - 1 {
                        if d == 0 {
                            return Some(t_enter);
                        }
                        // The entry point lies on this cell's boundary: jump from here.
                        t = t_enter;
                        break;
                    }
                }
            }
            // Every point within (d − 1) cells of the current one is free.
            t += f64::from(map[idx] - 1) * res;
            if t > range_max_m {
                return None;
            }
            (px, py) = (lx + t * cos, ly + t * sin);
            match locate(px, py) {
                Some(c) => (cx, cy, idx) = c,
                None => return Some(t), // only by rounding, on the image border
            }
        }
    }
}

/// Per-axis DDA constants of a ray.
struct Axis {
    /// Padded flat-index step (0 if the ray does not move along this axis).
    step: isize,
    /// Metres of ray per cell along this axis (infinite if the ray does not move along it).
    dt_m: f64,
    /// 1 / direction component.
    inv_dir: f64,
    /// 1 if the next boundary is the cell's upper one, 0 if its lower one.
    upper: f64,
}

impl Axis {
    fn new(dir: f64, res: f64, flat_step: isize) -> Self {
        if dir > 0.0 {
            Axis { step: flat_step, dt_m: res / dir, inv_dir: 1.0 / dir, upper: 1.0 }
        } else if dir < 0.0 {
            Axis { step: -flat_step, dt_m: -res / dir, inv_dir: 1.0 / dir, upper: 0.0 }
        } else {
            Axis { step: 0, dt_m: f64::INFINITY, inv_dir: 0.0, upper: 0.0 }
        }
    }

    /// Metres of ray from coordinate `local` (in cell `cell`) to the next cell boundary.
    #[inline]
    fn first_crossing_m(&self, local: f64, cell: f64, res: f64) -> f64 {
        if self.step == 0 { f64::INFINITY } else { ((cell + self.upper) * res - local) * self.inv_dir }
    }
}

/// The ray caster's map: for a `w × h` free mask in grid order, a `(w + 2) × (h + 2)` array
/// (obstacle border) of chessboard distances in cells from each cell to the nearest obstacle
/// cell, 0 for obstacles, capped at 255. Two-pass exact chamfer transform.
pub(super) fn padded_chessboard_distance(free: &[bool], w: usize, h: usize) -> Vec<u8> {
    let s = w + 2;
    let mut d = vec![0u8; s * (h + 2)];
    for (y, row) in free.chunks_exact(w).enumerate() {
        for (x, &f) in row.iter().enumerate() {
            d[(y + 1) * s + x + 1] = if f { u8::MAX } else { 0 };
        }
    }
    for y in 1..=h {
        for x in 1..=w {
            let i = y * s + x;
            if d[i] != 0 {
                let m = d[i - 1].min(d[i - s - 1]).min(d[i - s]).min(d[i - s + 1]);
                d[i] = d[i].min(m.saturating_add(1));
            }
        }
    }
    for y in (1..=h).rev() {
        for x in (1..=w).rev() {
            let i = y * s + x;
            if d[i] != 0 {
                let m = d[i + 1].min(d[i + s + 1]).min(d[i + s]).min(d[i + s - 1]);
                d[i] = d[i].min(m.saturating_add(1));
            }
        }
    }
    d
}

/// The same ray query as [`World::cast_ray`], answered by parry's ray cast against the world's
/// obstacle rectangles (a [`parry2d::shape::Compound`] with a BVH). Slower; kept to check and
/// benchmark the DDA against an independent implementation. Computes in f32 internally.
pub struct ParryRaycaster {
    obstacles: ObstacleGeometry,
}

impl ParryRaycaster {
    /// Builds the obstacle geometry of `world` (merged rectangles plus four boundary boxes).
    pub fn new(world: &World) -> Self {
        Self { obstacles: ObstacleGeometry::from_world(world) }
    }

    /// Distance in metres to the first obstacle along the ray, `None` beyond `range_max_m`;
    /// `Some(0.0)` from inside an obstacle.
    pub fn cast_ray(&self, origin: WorldPoint, angle_rad: f64, range_max_m: f64) -> Option<f64> {
        self.obstacles.cast_ray_m(origin, angle_rad, range_max_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridGeometry;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    /// 10 x 10 cells of 0.1 m at origin (-0.5, -0.5); obstacle column x = 7, a block at (2, 2).
    fn small_world() -> World {
        let g = GridGeometry::new(WorldPoint::new(-0.5, -0.5), 0.1, 10, 10);
        let mut free = vec![true; g.len()];
        for y in 0..10 {
            free[y * 10 + 7] = false;
        }
        free[2 * 10 + 2] = false;
        World::from_free_mask("small", g, free).unwrap()
    }

    #[test]
    fn hits_cell_boundaries_exactly() {
        let w = small_world();
        // From x = 0.05 (cell 5) towards +x: obstacle column 7 starts at x = -0.5 + 0.7 = 0.2.
        let d = w.cast_ray(WorldPoint::new(0.05, 0.03), 0.0, 5.0).unwrap();
        assert!((d - 0.15).abs() < 1e-12, "{d}");
        // At 45°: enters column 7 at x = 0.2, i.e. after 0.15·√2.
        let d = w.cast_ray(WorldPoint::new(0.05, -0.45), PI / 4.0, 5.0).unwrap();
        assert!((d - 0.15 * 2f64.sqrt()).abs() < 1e-12, "{d}");
        // Towards -x: the image border at x = -0.5.
        let d = w.cast_ray(WorldPoint::new(0.05, 0.33), PI, 5.0).unwrap();
        assert!((d - 0.55).abs() < 1e-12, "{d}");
        // Downwards onto the block at cell (2, 2) = [-0.3, -0.2] x [-0.3, -0.2].
        let d = w.cast_ray(WorldPoint::new(-0.25, 0.4), -PI / 2.0, 5.0).unwrap();
        assert!((d - 0.6).abs() < 1e-12, "{d}");
        // Range limit.
        assert_eq!(w.cast_ray(WorldPoint::new(0.05, 0.03), 0.0, -1.0), None);
        assert_eq!(w.cast_ray(WorldPoint::new(0.05, 0.03), 0.0, 0.149), None);
        assert!(w.cast_ray(WorldPoint::new(0.05, 0.03), 0.0, 0.1501).is_some());
        // Inside an obstacle / outside the image / NaN.
        assert_eq!(w.cast_ray(WorldPoint::new(0.25, 0.0), 1.0, 5.0), Some(0.0));
        assert_eq!(w.cast_ray(WorldPoint::new(-0.6, 0.0), 0.0, 5.0), Some(0.0));
        assert_eq!(w.cast_ray(WorldPoint::new(f64::NAN, 0.0), 0.0, 5.0), Some(0.0));
        assert_eq!(w.cast_ray(WorldPoint::new(0.0, 0.0), f64::NAN, 5.0), None);
        assert_eq!(w.cast_ray_dir(WorldPoint::new(0.0, 0.0), 0.0, 0.0, 5.0), None);
        assert_eq!(w.cast_ray_dir(WorldPoint::new(0.25, 0.0), 0.0, 0.0, 5.0), Some(0.0));
        let d = w.cast_ray_dir(WorldPoint::new(0.05, -0.45), 3.0, 3.0, 5.0).unwrap();
        assert!((d - 0.15 * 2f64.sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn dda_matches_parry_on_random_rays() {
        let w = super::super::catalog::resolve_world("cave", Default::default()).unwrap().world;
        let parry = ParryRaycaster::new(&w);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut n, mut hits) = (0, 0);
        while n < 3000 {
            let p = WorldPoint::new(rng.random_range(0.0..16.0), rng.random_range(0.0..16.0));
            if !w.is_free_point(p) {
                continue;
            }
            n += 1;
            let a = rng.random_range(-PI..PI);
            let range = rng.random_range(0.5..10.0);
            let d = w.cast_ray(p, a, range);
            let q = parry.cast_ray(p, a, range);
            match (d, q) {
                (Some(d), Some(q)) => {
                    hits += 1;
                    assert!((d - q).abs() < 1e-3, "{p:?} {a}: dda {d} parry {q}");
                }
                (None, None) => {}
                // Only allowed right at the range limit.
                (Some(d), None) | (None, Some(d)) => assert!((d - range).abs() < 1e-3),
            }
        }
        assert!(hits > 500, "{hits}");
    }

    /// Reference: the first non-free cell along the segment by the generic traversal.
    fn reference_cast(w: &World, p: WorldPoint, a: f64, range: f64) -> Option<f64> {
        let to = WorldPoint::new(p.x_m + range * a.cos(), p.y_m + range * a.sin());
        let mut hit = None;
        crate::grid::traverse_segment(w.geometry(), p, to, |c| {
            if w.is_free(c.cell) {
                std::ops::ControlFlow::Continue(())
            } else {
                hit = Some(c.t_enter_m);
                std::ops::ControlFlow::Break(())
            }
        });
        hit
    }

    #[test]
    fn skipping_dda_matches_plain_traversal() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let g = GridGeometry::new(WorldPoint::new(-3.0, 1.0), 0.05, 300, 200);
        // Open space with random boxes and isolated obstacle cells.
        let mut free = vec![true; g.len()];
        for _ in 0..40 {
            let (x0, y0) = (rng.random_range(0..300), rng.random_range(0..200));
            let (bw, bh) = (rng.random_range(1..30), rng.random_range(1..30));
            for y in y0..(y0 + bh).min(200) {
                for x in x0..(x0 + bw).min(300) {
                    free[y * 300 + x] = false;
                }
            }
        }
        for _ in 0..300 {
            free[rng.random_range(0..g.len())] = false;
        }
        let w = World::from_free_mask("boxes", g, free).unwrap();
        let mut n = 0;
        while n < 20_000 {
            let p = WorldPoint::new(rng.random_range(-3.0..12.0), rng.random_range(1.0..11.0));
            if !w.is_free_point(p) {
                continue;
            }
            n += 1;
            let a = rng.random_range(-PI..PI);
            let range = rng.random_range(0.1..20.0);
            let fast = w.cast_ray(p, a, range);
            // The segment's end cell is visited too: beyond `range` is no hit.
            let slow = reference_cast(&w, p, a, range).filter(|&t| t <= range);
            match (fast, slow) {
                (Some(f), Some(s)) => assert!((f - s).abs() < 1e-9, "{p:?} {a}: {f} vs {s}"),
                (None, None) => {}
                _ => panic!("{p:?} {a} {range}: {fast:?} vs {slow:?}"),
            }
        }
    }

    #[test]
    fn chessboard_distance_is_exact() {
        let free = [true, true, true, true, true, false, true, true, true, true, true, true];
        let d = padded_chessboard_distance(&free, 4, 3);
        // Interior rows (grid rows 0..3), columns 1..=4 of the padded 6-wide array.
        let rows: Vec<&[u8]> = (1..=3).map(|y| &d[y * 6 + 1..y * 6 + 5]).collect();
        assert_eq!(rows, vec![&[1, 1, 1, 1][..], &[1, 0, 1, 1][..], &[1, 1, 1, 1][..]]);
        let free = vec![true; 7 * 7];
        let d = padded_chessboard_distance(&free, 7, 7);
        assert_eq!(d[4 * 9 + 4], 4);
        assert_eq!(d[2 * 9 + 3], 2);
    }
}
