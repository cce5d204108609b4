//! Expected information gain of a range scan (Holz et al. 2010, sec. 3.2): the decrease of map
//! entropy `H = −Σ [p ln p + (1 − p) ln(1 − p)]` (natural log, nats) when a scan taken at a pose is
//! simulated on the current reflection grid and integrated with the crate's own ray model.
//!
//! # The simulated scan
//!
//! Every beam of the [`LaserConfig`] (`angle_min_rad() + i · angle_increment_rad()` from the pose's
//! heading) is cast from the pose through the *current* grid, with the same cell traversal as
//! [`ReflectionGrid::integrate_beam`]:
//!
//! * it stops at the first cell the current map holds to be an obstacle — observed with
//!   reflection probability `p > 0.5` (`#hits > #misses`: the map thinks a beam is more likely
//!   reflected there than not) — and that cell gets a hit;
//! * every cell before it gets a miss, unknown cells included (unknown space is assumed free and
//!   is observed);
//! * a beam that meets no obstacle counts misses up to the range maximum, its end cell included,
//!   exactly like a `+inf` reading in [`crate::mapping::integrate_scan`]; a beam that leaves the
//!   grid stops there.
//!
//! Cells touched by several beams accumulate several counts, as a real integration would. Only
//! touched cells change, so the gain is summed over them alone. Misses only ever go to cells with
//! `p ≤ 0.5` and hits to cells with `p > 0.5`, so every touched cell moves towards certainty: the
//! gain per cell lies in `[0, ln 2]`, an unknown cell gains exactly `ln 2` (it ends with `p = 0`),
//! and a cell already at `p = 0` or `p = 1` gains nothing.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{CellCounts, GridGeometry, ReflectionGrid, traverse_segment};
use crate::nodes::LaserConfig;
use std::f64::consts::LN_2;
use std::ops::ControlFlow;

/// Entropy in nats of a cell with reflection probability `p`: `−p ln p − (1 − p) ln(1 − p)`,
/// 0 at `p = 0` and `p = 1`, `ln 2` at `p = 0.5`.
pub fn binary_entropy_nats(p: f64) -> f64 {
    if p <= 0.0 || p >= 1.0 { 0.0 } else { -(p * p.ln() + (1.0 - p) * (1.0 - p).ln()) }
}

/// Entropy in nats of one cell of the reflection grid: `ln 2` when unknown (the prior 0.5),
/// else [`binary_entropy_nats`] of `#hits / (#hits + #misses)` (in `f64`).
pub fn cell_entropy_nats(counts: CellCounts) -> f64 {
    if counts.is_unknown() {
        return LN_2;
    }
    let hits = f64::from(counts.hits);
    binary_entropy_nats(hits / (hits + f64::from(counts.misses)))
}

/// Entropy in nats of the whole grid, `Σ` [`cell_entropy_nats`] (O(cells): for tests and
/// diagnostics, not for the strategy).
pub fn map_entropy_nats(grid: &ReflectionGrid) -> f64 {
    grid.counts().iter().map(|&c| cell_entropy_nats(c)).sum()
}

/// What one simulated scan would do to the map.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScanGain {
    /// The expected information gain `I(p) = H(before) − H(after)`, nats (≥ 0).
    pub gain_nats: f64,
    /// Distinct unknown cells the scan would observe (each gains exactly `ln 2`).
    pub unknown_cells: usize,
    /// Distinct observed cells with `0 < p < 1` whose counts the scan would change.
    pub uncertain_cells: usize,
}

// What a simulated beam does in a cell: one byte per cell of the prepared map. Below `FREE` a
// class; from `FREE` on a certain-free cell (p = 0: a miss leaves it at p = 0), holding its
// chessboard distance `d ≥ 1` to the nearest cell that is not certain-free as `FREE − 1 + d`.
/// Unknown: the first miss observes it (`ln 2`), further ones change nothing.
const UNKNOWN: u8 = 0;
/// `0 < p ≤ 0.5`: every miss counts.
const UNCERTAIN_FREE: u8 = 1;
/// `p = 1`, and the ring of cells around the grid: the beam stops, gaining nothing.
const STOP: u8 = 2;
/// `0.5 < p < 1`: the beam stops with a hit that counts.
const UNCERTAIN_OBSTACLE: u8 = 3;
/// The first certain-free code (distance 1).
const FREE: u8 = 4;
/// The largest distance stored.
const FREE_DISTANCE_MAX: u8 = u8::MAX - FREE + 1;
/// A beam in a certain-free cell at distance `d` from anything else jumps ahead `d − 2` cells
/// along its major axis (every cell it passes then is certain-free, so nothing to count) when
/// `d` is at least this; below, single steps are cheaper than the jump's divisions.
const JUMP_MIN_DISTANCE: u8 = 255;

fn class_of(c: CellCounts) -> u8 {
    match (c.hits, c.misses) {
        (0, 0) => UNKNOWN,
        (0, _) => FREE - 1 + FREE_DISTANCE_MAX,
        (_, 0) => STOP,
        (h, m) if h > m => UNCERTAIN_OBSTACLE,
        _ => UNCERTAIN_FREE,
    }
}

/// The chessboard distance held by a prepared cell byte (0 for cells that are not certain-free).
#[inline(always)]
fn free_distance(b: u8) -> u8 {
    b.saturating_sub(FREE - 1)
}

/// An uncertain cell touched by the current scan, by padded index, and what the scan adds.
#[derive(Debug, Clone, Copy)]
struct TouchedCell {
    padded: u32,
    add_hits: u32,
    add_misses: u32,
}

/// Reusable buffers for simulated scans: the prepared map (one byte per cell, padded by a ring
/// of stopping cells so that beams need no bounds test), a bitmap of the cells touched by the
/// current scan (all clear between scans) and the uncertain cells it touched. Allocates only when
/// the grid grows. `Send`, no interior mutability.
#[derive(Debug, Clone, Default)]
pub struct GainScratch {
    cells: Vec<u8>,
    /// Grid width + 2.
    padded_width: usize,
    seen: Vec<u64>,
    /// For touched uncertain cells: their index in `touched`.
    slot: Vec<u32>,
    touched: Vec<TouchedCell>,
}

impl GainScratch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Classifies every cell of `grid` and computes the free distances (O(cells); cells outside
    /// the observed box are unknown).
    fn prepare(&mut self, grid: &ReflectionGrid) {
        let geometry = grid.geometry();
        let (w, h) = (geometry.width as usize, geometry.height as usize);
        let (pw, ph) = (w + 2, h + 2);
        self.padded_width = pw;
        let cells = &mut self.cells;
        cells.clear();
        cells.resize(pw * ph, UNKNOWN);
        cells[..pw].fill(STOP);
        cells[(ph - 1) * pw..].fill(STOP);
        for row in cells.chunks_exact_mut(pw) {
            row[0] = STOP;
            row[pw - 1] = STOP;
        }
        if let Some((x0, y0, x1, y1)) = grid.observed_bounds() {
            let counts = grid.counts();
            let (x1, y1) = (x1.min(w - 1), y1.min(h - 1));
            for y in y0..=y1 {
                let src = &counts[y * w + x0..=y * w + x1];
                let dst = &mut cells[(y + 1) * pw + x0 + 1..=(y + 1) * pw + x1 + 1];
                for (d, &c) in dst.iter_mut().zip(src) {
                    *d = class_of(c);
                }
            }
            // Exact chessboard distances by two raster passes over the box (everything outside
            // it is unknown, distance 0), capped at FREE_DISTANCE_MAX.
            let rows = y0 + 1..=y1 + 1;
            let cols = x0 + 1..=x1 + 1;
            for py in rows.clone() {
                for i in cols.clone().map(|px| py * pw + px) {
                    if cells[i] >= FREE {
                        let n = free_distance(cells[i - 1])
                            .min(free_distance(cells[i - pw - 1]))
                            .min(free_distance(cells[i - pw]))
                            .min(free_distance(cells[i - pw + 1]));
                        cells[i] = FREE + n.min(FREE_DISTANCE_MAX - 1);
                    }
                }
            }
            for py in rows.rev() {
                for i in cols.clone().rev().map(|px| py * pw + px) {
                    if cells[i] >= FREE {
                        let n = free_distance(cells[i + 1])
                            .min(free_distance(cells[i + pw + 1]))
                            .min(free_distance(cells[i + pw]))
                            .min(free_distance(cells[i + pw - 1]));
                        cells[i] = cells[i].min(FREE + n.min(FREE_DISTANCE_MAX - 1));
                    }
                }
            }
        }
        self.seen.clear();
        self.seen.resize(pw * ph / 64 + 1, 0);
        if self.slot.len() < pw * ph {
            self.slot.resize(pw * ph, 0);
        }
        self.touched.clear();
    }
}

/// Simulates scans on one state of a reflection grid, which it borrows (so it cannot change under
/// it). Creating it is O(cells); each [`Self::scan_gain`] then costs about one step per cell a
/// beam passes and allocates nothing.
pub struct ScanSimulator<'a> {
    grid: &'a ReflectionGrid,
    scratch: &'a mut GainScratch,
}

impl<'a> ScanSimulator<'a> {
    pub fn new(grid: &'a ReflectionGrid, scratch: &'a mut GainScratch) -> Self {
        scratch.prepare(grid);
        Self { grid, scratch }
    }

    /// The expected information gain `I(p)` in nats of a scan by `sensor` taken at `pose_in_map`
    /// (the sensor sits at the pose, beams relative to its heading), simulated as described in
    /// the module docs. Deterministic.
    pub fn expected_information_gain(&mut self, pose_in_map: Pose2, sensor: &LaserConfig) -> f64 {
        self.scan_gain(pose_in_map, sensor).gain_nats
    }

    /// [`Self::expected_information_gain`] with the counts of cells the scan would change.
    pub fn scan_gain(&mut self, pose_in_map: Pose2, sensor: &LaserConfig) -> ScanGain {
        let geometry = *self.grid.geometry();
        // The range maximum as a scan message carries it (`f32`), so that the simulated beams end
        // where a real `+inf` reading would be integrated.
        let range_max_m = f64::from(sensor.range_max_m as f32);
        if !pose_in_map.is_finite() || !range_max_m.is_finite() || range_max_m < 0.0 || geometry.is_empty() {
            return ScanGain::default();
        }
        let origin = pose_in_map.position();
        let (angle_min_rad, angle_increment_rad) = (sensor.angle_min_rad(), sensor.angle_increment_rad());
        let origin_inside = geometry.contains(geometry.cell_of(origin));
        let mut unknown_cells = 0;
        let scratch = &mut *self.scratch;
        let pw = scratch.padded_width;
        let mut cells = ScanCells {
            cells: &scratch.cells,
            seen: &mut scratch.seen,
            slot: &mut scratch.slot,
            touched: &mut scratch.touched,
        };
        for i in 0..sensor.beam_count {
            let angle = pose_in_map.theta_rad + (angle_min_rad + i as f64 * angle_increment_rad);
            let end = WorldPoint::new(
                origin.x_m + range_max_m * angle.cos(),
                origin.y_m + range_max_m * angle.sin(),
            );
            unknown_cells += if origin_inside && end.is_finite() {
                cast_beam(&geometry, &mut cells, pw, origin, end)
            } else {
                cast_beam_generic(&geometry, &mut cells, pw, origin, end)
            };
        }
        let gain = self.finish(unknown_cells);
        self.clear_seen(&geometry, origin, range_max_m, origin_inside);
        gain
    }

    /// The gain of the scan just cast.
    fn finish(&self, unknown_cells: usize) -> ScanGain {
        let counts = self.grid.counts();
        let (pw, w) = (self.scratch.padded_width, self.grid.geometry().width as usize);
        let uncertain: f64 = self
            .scratch
            .touched
            .iter()
            .map(|t| {
                let padded = t.padded as usize;
                let before = counts[(padded / pw - 1) * w + padded % pw - 1];
                let after = CellCounts {
                    hits: before.hits.saturating_add(t.add_hits),
                    misses: before.misses.saturating_add(t.add_misses),
                };
                cell_entropy_nats(before) - cell_entropy_nats(after)
            })
            .sum();
        ScanGain {
            gain_nats: unknown_cells as f64 * LN_2 + uncertain,
            unknown_cells,
            uncertain_cells: self.scratch.touched.len(),
        }
    }

    /// Clears the bits the scan set: the box of cells a beam from the origin's cell can reach
    /// (the whole bitmap for a sensor outside the grid).
    fn clear_seen(&mut self, geometry: &GridGeometry, origin: WorldPoint, range_max_m: f64, inside: bool) {
        let scratch = &mut *self.scratch;
        scratch.touched.clear();
        if !inside {
            scratch.seen.fill(0);
            return;
        }
        let pw = scratch.padded_width;
        let ph = geometry.height as usize + 2;
        let cell = geometry.cell_of(origin);
        let (px, py) = (cell.x as usize + 1, cell.y as usize + 1);
        // The end cell lies at most ceil(range / resolution) + 1 cells from the origin's cell.
        let reach = ((range_max_m / geometry.resolution_m).ceil() as usize).saturating_add(2);
        let (x0, x1) = (px.saturating_sub(reach), px.saturating_add(reach).min(pw - 1));
        let (y0, y1) = (py.saturating_sub(reach), py.saturating_add(reach).min(ph - 1));
        for y in y0..=y1 {
            let (a, b) = ((y * pw + x0) / 64, (y * pw + x1) / 64);
            scratch.seen[a..=b].fill(0);
        }
    }
}

/// The expected information gain `I(p)` in nats of a scan by `sensor` taken at `pose_in_map`,
/// simulated on `grid` as described in the module docs. Prepares `scratch` for `grid` first
/// (O(cells)): to score many poses on one map, use one [`ScanSimulator`].
pub fn expected_information_gain(
    grid: &ReflectionGrid,
    pose_in_map: Pose2,
    sensor: &LaserConfig,
    scratch: &mut GainScratch,
) -> f64 {
    ScanSimulator::new(grid, scratch).expected_information_gain(pose_in_map, sensor)
}

/// [`expected_information_gain`] with the counts of cells the scan would change.
pub fn simulate_scan_gain(
    grid: &ReflectionGrid,
    pose_in_map: Pose2,
    sensor: &LaserConfig,
    scratch: &mut GainScratch,
) -> ScanGain {
    ScanSimulator::new(grid, scratch).scan_gain(pose_in_map, sensor)
}

/// The buffers one scan writes, split out of [`GainScratch`] so that the hot loop holds plain
/// slices (no reloads through the struct after each store).
struct ScanCells<'s> {
    cells: &'s [u8],
    seen: &'s mut [u64],
    slot: &'s mut [u32],
    touched: &'s mut Vec<TouchedCell>,
}

impl ScanCells<'_> {
    /// One more simulated hit or miss on the uncertain cell at padded index `padded`.
    #[inline(never)]
    fn touch_uncertain(&mut self, padded: usize, hit: bool) {
        let (word, bit) = (padded / 64, 1u64 << (padded % 64));
        if self.seen[word] & bit == 0 {
            self.seen[word] |= bit;
            self.slot[padded] = self.touched.len() as u32;
            self.touched.push(TouchedCell { padded: padded as u32, add_hits: 0, add_misses: 0 });
        }
        let t = &mut self.touched[self.slot[padded] as usize];
        if hit {
            t.add_hits = t.add_hits.saturating_add(1);
        } else {
            t.add_misses = t.add_misses.saturating_add(1);
        }
    }

    /// Marks the unknown cell at padded index `padded` observed; 1 the first time, else 0.
    #[inline(always)]
    fn observe_unknown(&mut self, padded: usize) -> usize {
        let (word, bit) = (padded / 64, 1u64 << (padded % 64));
        let old = self.seen[word];
        self.seen[word] = old | bit;
        usize::from(old & bit == 0)
    }

    /// What a beam does in the cell at padded index `padded`, whatever its class: counts it;
    /// returns (first observation of an unknown cell, whether the beam goes on).
    fn visit(&mut self, padded: usize) -> (usize, bool) {
        match self.cells[padded] {
            UNKNOWN => (self.observe_unknown(padded), true),
            UNCERTAIN_FREE => {
                self.touch_uncertain(padded, false);
                (0, true)
            }
            UNCERTAIN_OBSTACLE => {
                self.touch_uncertain(padded, true);
                (0, false)
            }
            STOP => (0, false),
            _ => (0, true),
        }
    }
}

/// Fixed-point scale of the traversal's segment parameter (0 at the sensor, 1 at the range
/// maximum): integer steps are exact, so jumps over free space land exactly where single steps
/// would, and comparisons are one-cycle integer compares.
const T_ONE: f64 = (1u64 << 52) as f64;
/// Parameters beyond this (a crossing far beyond the segment's end) saturate.
const T_NEVER: u64 = 1 << 62;

/// A traversal parameter in fixed point.
#[inline]
fn fixed(t: f64) -> u64 {
    if t * T_ONE < T_NEVER as f64 { (t * T_ONE).round() as u64 } else { T_NEVER }
}

/// Casts one simulated beam `origin → end` (the range-maximum point; `origin` inside the grid)
/// and returns the unknown cells it observed first in this scan.
///
/// The traversal of `ReflectionGrid::integrate_beam` (Amanatides & Woo: from the origin's cell,
/// step into the neighbour across the next cell boundary the segment crosses, `x` first on a tie,
/// `|Δx| + |Δy|` steps in all) with the parameters of the boundary crossings in fixed point (2⁻⁵²,
/// the precision `f64` has near 1); stepping over padded indices, so the ring of `STOP` cells ends
/// a beam that leaves the grid, as does the first obstacle.
#[inline]
fn cast_beam(
    geometry: &GridGeometry,
    cells: &mut ScanCells<'_>,
    pw: usize,
    origin: WorldPoint,
    end: WorldPoint,
) -> usize {
    let res = geometry.resolution_m;
    let gx0 = (origin.x_m - geometry.origin.x_m) / res;
    let gy0 = (origin.y_m - geometry.origin.y_m) / res;
    let gx1 = (end.x_m - geometry.origin.x_m) / res;
    let gy1 = (end.y_m - geometry.origin.y_m) / res;
    let pw = pw as isize;
    let (dx, dy) = (gx1 - gx0, gy1 - gy0);
    let (cx, cy) = (gx0.floor() as i64, gy0.floor() as i64);
    let (ex, ey) = (gx1.floor() as i64, gy1.floor() as i64);
    let (step_x, t_max_x, t_delta_x) = axis(gx0, dx);
    let (step_y, t_max_y, t_delta_y) = axis(gy0, dy);
    let (mut tx, dtx, mut ty, dty) = (fixed(t_max_x), fixed(t_delta_x), fixed(t_max_y), fixed(t_delta_y));
    // Parameter per cell along the major axis: jumps are measured in it.
    let dt_major = dtx.min(dty);
    let (step_x, stride_y) = (step_x as isize, step_y as isize * pw);
    let mut idx = (cy as isize + 1) * pw + cx as isize + 1;
    let mut remaining = (ex - cx).unsigned_abs() + (ey - cy).unsigned_abs();
    let mut unknown = 0;
    let cells_of = cells.cells;
    loop {
        let i = idx as usize;
        let b = cells_of[i];
        if b >= FREE {
            let d = b - (FREE - 1);
            if d >= JUMP_MIN_DISTANCE && remaining > 0 && dt_major < T_NEVER {
                // Every point of the segment up to `d − 2` major-axis cells beyond the next
                // crossing lies within chessboard distance d − 1 of this cell: certain-free.
                // Take every crossing before that parameter at once.
                let target = tx.min(ty).saturating_add(u64::from(d - 2) * dt_major);
                let nx = if tx < target { (target - tx).div_ceil(dtx) } else { 0 };
                let ny = if ty < target { (target - ty).div_ceil(dty) } else { 0 };
                if nx + ny >= remaining {
                    return unknown; // the rest of the beam is certain-free
                }
                remaining -= nx + ny;
                tx = tx.saturating_add(nx * dtx);
                ty = ty.saturating_add(ny * dty);
                idx += nx as isize * step_x + ny as isize * stride_y;
                continue;
            }
        } else if b == UNKNOWN {
            unknown += cells.observe_unknown(i);
        } else {
            let (_, go_on) = cells.visit(i);
            if !go_on {
                return unknown;
            }
        }
        if remaining == 0 {
            return unknown;
        }
        remaining -= 1;
        let go_x = tx <= ty;
        tx = if go_x { tx + dtx } else { tx };
        ty = if go_x { ty } else { ty + dty };
        idx += if go_x { step_x } else { stride_y };
    }
}

/// [`cast_beam`] through the generic [`traverse_segment`], for a sensor outside the grid.
fn cast_beam_generic(
    geometry: &GridGeometry,
    cells: &mut ScanCells<'_>,
    pw: usize,
    origin: WorldPoint,
    end: WorldPoint,
) -> usize {
    let mut entered = false;
    let mut unknown = 0;
    traverse_segment(geometry, origin, end, |crossing| {
        if geometry.flat_index(crossing.cell).is_none() {
            return if entered { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
        }
        entered = true;
        let (first, go_on) = cells.visit((crossing.cell.y as usize + 1) * pw + crossing.cell.x as usize + 1);
        unknown += first;
        if go_on { ControlFlow::Continue(()) } else { ControlFlow::Break(()) }
    });
    unknown
}

/// Step direction, parameter of the first boundary crossing and parameter per cell along one axis,
/// exactly as in [`ReflectionGrid::integrate_beam`].
#[inline]
fn axis(start: f64, delta: f64) -> (i64, f64, f64) {
    if delta > 0.0 {
        (1, (start.floor() + 1.0 - start) / delta, 1.0 / delta)
    } else if delta < 0.0 {
        (-1, (start - start.floor()) / -delta, -1.0 / delta)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::integrate_scan;
    use crate::message::Scan;
    use rand::{Rng, SeedableRng};

    /// A grid (origin 0) from an ASCII picture, first line the top row: `#` occupied (5 hits),
    /// `.` free (5 misses), `?` unknown.
    fn grid_from_picture(rows: &[&str], resolution_m: f64) -> ReflectionGrid {
        let (width, height) = (rows[0].len() as u32, rows.len() as u32);
        let mut grid =
            ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), resolution_m, width, height));
        for (row, line) in rows.iter().enumerate() {
            let y = height as usize - 1 - row;
            for (x, c) in line.bytes().enumerate() {
                let counts = match c {
                    b'#' => CellCounts { hits: 5, misses: 0 },
                    b'.' => CellCounts { hits: 0, misses: 5 },
                    _ => CellCounts::default(),
                };
                grid.set(y * width as usize + x, counts);
            }
        }
        grid
    }

    fn single_beam() -> LaserConfig {
        LaserConfig { beam_count: 1, fov_deg: 0.0, range_max_m: 8.0, range_noise_sigma_m: 0.0 }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn entropy_values() {
        assert_eq!(binary_entropy_nats(0.0), 0.0);
        assert_eq!(binary_entropy_nats(1.0), 0.0);
        assert!(close(binary_entropy_nats(0.5), LN_2));
        assert_eq!(cell_entropy_nats(CellCounts::default()), LN_2);
        assert_eq!(cell_entropy_nats(CellCounts { hits: 0, misses: 3 }), 0.0);
        assert_eq!(cell_entropy_nats(CellCounts { hits: 3, misses: 0 }), 0.0);
        // p = 1/4: −(¼ ln ¼ + ¾ ln ¾) = 0.5623351446188083.
        assert!(close(cell_entropy_nats(CellCounts { hits: 1, misses: 3 }), 0.562_335_144_618_808_3));
    }

    /// A single beam through 5 unknown cells into known free space: exactly 5 ln 2.
    #[test]
    fn single_beam_through_unknown_cells_gains_k_ln2() {
        // Row 1 (the middle one): robot at x = 0, unknown x = 2..=6, free beyond; 1 m cells.
        let g = grid_from_picture(&["############", "..?????.....", "############"], 1.0);
        let mut scratch = GainScratch::new();
        let pose = Pose2::new(0.5, 1.5, 0.0);
        let gain = simulate_scan_gain(&g, pose, &single_beam(), &mut scratch);
        assert_eq!(gain.unknown_cells, 5);
        assert_eq!(gain.uncertain_cells, 0);
        assert!(close(gain.gain_nats, 5.0 * LN_2), "{gain:?}");
        // Facing the other way the beam leaves the grid at once: nothing to gain.
        let back = expected_information_gain(
            &g,
            Pose2::new(0.5, 1.5, std::f64::consts::PI),
            &single_beam(),
            &mut scratch,
        );
        assert_eq!(back, 0.0);
    }

    /// The beam stops at the first obstacle (p > 0.5): cells behind it do not count; uncertain
    /// cells gain what their new counts give (hand-computed).
    #[test]
    fn beam_stops_at_obstacles_and_uncertain_cells_gain_their_entropy_change() {
        let mut g = grid_from_picture(&["..??.?????"], 1.0);
        // (4, 0): p = 1/4, gets a miss → 1/5; (5, 0): p = 3/4 obstacle, gets the hit → 4/5.
        g.set(4, CellCounts { hits: 1, misses: 3 });
        g.set(5, CellCounts { hits: 3, misses: 1 });
        let mut scratch = GainScratch::new();
        let gain = simulate_scan_gain(&g, Pose2::new(0.5, 0.5, 0.0), &single_beam(), &mut scratch);
        // H(1/4) − H(1/5) = 0.5623351446188083 − 0.5004024235381879; H(3/4) − H(4/5) the same.
        let uncertain = 2.0 * (0.562_335_144_618_808_3 - 0.500_402_423_538_187_9);
        assert_eq!(gain.unknown_cells, 2, "x = 2, 3; x = 6..9 lie behind the obstacle");
        assert_eq!(gain.uncertain_cells, 2);
        assert!(close(gain.gain_nats, 2.0 * LN_2 + uncertain), "{gain:?}");
        // An observed p = 0.5 cell is no obstacle: the beam passes and makes it p = 1/3.
        g.set(5, CellCounts { hits: 1, misses: 1 });
        let gain = simulate_scan_gain(&g, Pose2::new(0.5, 0.5, 0.0), &single_beam(), &mut scratch);
        assert_eq!(gain.unknown_cells, 5, "x = 2, 3, 6, 7, 8 (the range maximum ends in x = 8)");
        let h_third = binary_entropy_nats(1.0 / 3.0);
        assert!(close(
            gain.gain_nats,
            5.0 * LN_2 + (0.562_335_144_618_808_3 - 0.500_402_423_538_187_9) + LN_2 - h_third
        ));
    }

    /// Cells touched by several beams accumulate several counts.
    #[test]
    fn repeated_touches_accumulate() {
        let mut g = grid_from_picture(&["...", "...", "..."], 1.0);
        g.set(4, CellCounts { hits: 1, misses: 1 });
        // Three beams over 2°, all through the centre cell first (the sensor sits in it).
        let sensor = LaserConfig { beam_count: 3, fov_deg: 2.0, range_max_m: 1.2, range_noise_sigma_m: 0.0 };
        let mut scratch = GainScratch::new();
        let gain = simulate_scan_gain(&g, Pose2::new(1.5, 1.5, 0.0), &sensor, &mut scratch);
        assert_eq!(gain.uncertain_cells, 1);
        // (1, 1) gets 3 misses: p = 1/5.
        assert!(close(gain.gain_nats, LN_2 - 0.500_402_423_538_187_9), "{gain:?}");
    }

    #[test]
    fn fully_known_space_gains_nothing() {
        // Every cell observed with p = 0 or p = 1, a room with walls and an obstacle inside.
        #[rustfmt::skip]
        let room = grid_from_picture(&[
            "##########",
            "#........#",
            "#...##...#",
            "#........#",
            "##########",
        ], 0.25);
        let mut scratch = GainScratch::new();
        let sensor = LaserConfig::default();
        for k in 0..16 {
            let pose = Pose2::new(0.4 + 0.1 * k as f64, 0.35 + 0.03 * k as f64, 0.4 * k as f64);
            assert_eq!(expected_information_gain(&room, pose, &sensor, &mut scratch), 0.0, "pose {pose:?}");
        }
    }

    #[test]
    fn fully_unknown_space_gains_ln2_per_distinct_cell() {
        let geometry = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 200, 200);
        let grid = ReflectionGrid::new(geometry);
        let sensor = LaserConfig::default();
        let mut scratch = GainScratch::new();
        let pose = Pose2::new(0.013, -0.021, 0.3);
        let gain = simulate_scan_gain(&grid, pose, &sensor, &mut scratch);
        // The distinct cells the scan covers, by the generic traversal.
        let mut covered = vec![false; geometry.len()];
        for i in 0..sensor.beam_count {
            let a = pose.theta_rad + sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad();
            let end = WorldPoint::new(pose.x_m + 8.0 * a.cos(), pose.y_m + 8.0 * a.sin());
            traverse_segment(&geometry, pose.position(), end, |c| {
                if let Some(f) = geometry.flat_index(c.cell) {
                    covered[f] = true;
                }
                ControlFlow::Continue(())
            });
        }
        let distinct = covered.iter().filter(|&&c| c).count();
        assert!(gain.gain_nats > 0.0);
        assert!(gain.gain_nats <= distinct as f64 * LN_2 + 1e-9);
        assert_eq!(gain.unknown_cells, distinct);
        assert!(close(gain.gain_nats, distinct as f64 * LN_2));
    }

    /// Without obstacles, the simulated gain is exactly the entropy drop of really integrating an
    /// all-`+inf` scan (the crate's ray model), on a map of mixed counts.
    #[test]
    fn matches_a_real_integration_of_a_max_range_scan() {
        let geometry = GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.05, 300, 260);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut grid = ReflectionGrid::new(geometry);
        for flat in 0..geometry.len() {
            let counts = match rng.random_range(0..4) {
                0 => CellCounts::default(),
                1 => CellCounts { hits: 0, misses: rng.random_range(1..5) },
                // p ≤ 0.5: never an obstacle, so no beam stops.
                _ => {
                    let hits = rng.random_range(1..4);
                    CellCounts { hits, misses: hits + rng.random_range(0..4) }
                }
            };
            grid.set(flat, counts);
        }
        let sensor = LaserConfig::default();
        let mut scratch = GainScratch::new();
        for pose in [Pose2::new(6.31, 4.47, 0.2), Pose2::new(0.2, -1.8, 1.0), Pose2::new(12.0, 9.0, -2.5)] {
            let gain = expected_information_gain(&grid, pose, &sensor, &mut scratch);
            let mut after = grid.clone();
            let scan = Scan {
                tick: 0,
                angle_min_rad: sensor.angle_min_rad(),
                angle_increment_rad: sensor.angle_increment_rad(),
                range_max_m: sensor.range_max_m as f32,
                ranges_m: vec![f32::INFINITY; sensor.beam_count],
            };
            integrate_scan(&mut after, pose, &scan, |_| {});
            let expected = map_entropy_nats(&grid) - map_entropy_nats(&after);
            assert!(gain > 0.0);
            assert!((gain - expected).abs() < 1e-6, "pose {pose:?}: {gain} vs {expected}");
        }
    }

    /// With obstacles, the gain equals the entropy drop of a reference simulation built on the
    /// generic traversal and `ReflectionGrid::set`.
    #[test]
    fn matches_a_reference_simulation_with_obstacles() {
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 240, 200);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut grid = ReflectionGrid::new(geometry);
        for flat in 0..geometry.len() {
            let counts = match rng.random_range(0..40) {
                0 => CellCounts { hits: rng.random_range(1..4), misses: 0 },
                1 => CellCounts { hits: 3, misses: 1 },
                2 => CellCounts { hits: 2, misses: 2 },
                3..=20 => CellCounts::default(),
                _ => CellCounts { hits: 0, misses: rng.random_range(1..4) },
            };
            grid.set(flat, counts);
        }
        let sensor = LaserConfig::default();
        let mut scratch = GainScratch::new();
        for k in 0..5 {
            let pose = Pose2::new(
                rng.random_range(0.5..11.5),
                rng.random_range(0.5..9.5),
                rng.random_range(-3.0..3.0),
            );
            let gain = simulate_scan_gain(&grid, pose, &sensor, &mut scratch);
            let mut after = grid.clone();
            for i in 0..sensor.beam_count {
                let a = pose.theta_rad + (sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad());
                let end = WorldPoint::new(pose.x_m + 8.0 * a.cos(), pose.y_m + 8.0 * a.sin());
                traverse_segment(&geometry, pose.position(), end, |c| {
                    let Some(f) = geometry.flat_index(c.cell) else { return ControlFlow::Break(()) };
                    let now = grid.get(f);
                    let seen = after.get(f);
                    if now.hits > now.misses {
                        after.set(f, CellCounts { hits: seen.hits + 1, ..seen });
                        ControlFlow::Break(())
                    } else {
                        after.set(f, CellCounts { misses: seen.misses + 1, ..seen });
                        ControlFlow::Continue(())
                    }
                });
            }
            let expected = map_entropy_nats(&grid) - map_entropy_nats(&after);
            assert!(gain.gain_nats > 0.0 && gain.uncertain_cells > 0, "pose {k}: {gain:?}");
            assert!((gain.gain_nats - expected).abs() < 1e-6, "pose {k}: {gain:?} vs {expected}");
        }
    }

    #[test]
    fn sensor_outside_the_grid_sees_the_grid_from_outside() {
        let grid = grid_from_picture(&["????"], 1.0);
        let mut scratch = GainScratch::new();
        let gain = simulate_scan_gain(&grid, Pose2::new(-2.5, 0.5, 0.0), &single_beam(), &mut scratch);
        assert_eq!(gain.unknown_cells, 4);
        assert_eq!(
            simulate_scan_gain(&grid, Pose2::new(f64::NAN, 0.5, 0.0), &single_beam(), &mut scratch).gain_nats,
            0.0
        );
    }
}
#[cfg(test)]
mod debug_tmp {
    use super::*;
    use crate::mapping::integrate_scan;
    use crate::message::Scan;
    use rand::{Rng, SeedableRng};
    #[test]
    fn debug_beams() {
        let geometry = GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.05, 300, 260);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut grid = ReflectionGrid::new(geometry);
        for flat in 0..geometry.len() {
            let counts = match rng.random_range(0..4) {
                0 => CellCounts::default(),
                1 => CellCounts { hits: 0, misses: rng.random_range(1..5) },
                _ => {
                    let hits = rng.random_range(1..4);
                    CellCounts { hits, misses: hits + rng.random_range(0..4) }
                }
            };
            grid.set(flat, counts);
        }
        let full = LaserConfig::default();
        let pose = Pose2::new(0.2, -1.8, 1.0);
        let mut scratch = GainScratch::new();
        for i in 0..181 {
            let a = pose.theta_rad + (full.angle_min_rad() + i as f64 * full.angle_increment_rad());
            let one = LaserConfig { beam_count: 1, fov_deg: 0.0, range_max_m: 8.0, range_noise_sigma_m: 0.0 };
            let p = Pose2::new(pose.x_m, pose.y_m, a);
            let gain = expected_information_gain(&grid, p, &one, &mut scratch);
            let mut after = grid.clone();
            let scan = Scan {
                tick: 0,
                angle_min_rad: 0.0,
                angle_increment_rad: 0.0,
                range_max_m: 8.0,
                ranges_m: vec![f32::INFINITY],
            };
            integrate_scan(&mut after, p, &scan, |_| {});
            let expected = map_entropy_nats(&grid) - map_entropy_nats(&after);
            if (gain - expected).abs() > 1e-6 {
                let changed: Vec<usize> =
                    (0..geometry.len()).filter(|&f| after.get(f) != grid.get(f)).collect();
                println!(
                    "beam {i} angle {a}: {gain} vs {expected}; changed {} first {:?} last {:?}",
                    changed.len(),
                    geometry.cell_at(changed[0]),
                    geometry.cell_at(*changed.last().unwrap())
                );
            }
        }
        panic!("done");
    }
}
