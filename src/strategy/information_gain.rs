//! Expected information gain of a range scan (Holz et al. 2010, sec. 3.2): the decrease of map
//! entropy `H = −Σ [p ln p + (1 − p) ln(1 − p)]` (natural log, nats) when a scan taken at a pose is
//! simulated on the current reflection grid and integrated with the crate's own ray model.
//!
//! # The simulated scan
//!
//! Every beam of the [`LaserConfig`] (`angle_min_rad() + i · angle_increment_rad()` from the pose's
//! heading) is cast from the pose through the *current* grid, with the cell traversal of
//! [`ReflectionGrid::integrate_beam`] (towards the range-maximum point):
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
//! gain per cell lies in `[0, ln 2]`, an unknown cell gains exactly `ln 2` (it ends with `p = 0`,
//! however many beams pass it), and a cell already at `p = 0` or `p = 1` gains nothing.
//!
//! # How it is computed
//!
//! [`ScanSimulator::new`] reduces the grid once (O(cells)) to one byte per cell — unknown,
//! uncertain free, uncertain obstacle, stop (`p = 1`, and a ring around the grid so that beams need
//! no bounds test), or certain free with its chessboard distance to the nearest other cell — and a
//! summed-area table of the cells that are not certain. A scan then costs about one integer step
//! per cell its beams pass outside open known-free space:
//!
//! * the traversal is Amanatides & Woo's, as in `integrate_beam`, with the boundary-crossing
//!   parameters in fixed point (2⁻⁵², about the precision `f64` has near 1) instead of `f64`: the
//!   same cells, except where a beam passes within rounding of a cell corner (there the two
//!   disagree on which neighbour comes first, as two float evaluation orders would);
//! * in a certain-free cell at distance `d ≥ 8` from anything else the beam jumps `d − 2` cells
//!   ahead (exact in fixed point): the cells it skips are certain-free and would change nothing;
//! * unknown cells are marked with the scan's stamp and counted once at the end.
//!
//! [`ScanSimulator::gain_upper_bound`] bounds a scan's gain without casting it (`ln 2` per
//! uncertain or unknown cell in the scan's wedge), and [`ScanSimulator::scan_gain_if`] gives up
//! half-way when a bound shows the scan cannot be worth finishing: the decision-theoretic strategy
//! uses both to skip candidates that cannot win, without changing its choice.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{CellCounts, CellIndex, GridGeometry, ReflectionGrid, traverse_segment};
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
/// Margin, in cells, of the region [`ScanSimulator::gain_upper_bound`] counts: a traversal's
/// cells hold a point of the segment, and lie at most one cell off it where rounding decides.
const BOUND_MARGIN_CELLS: f64 = 2.0;
/// [`ScanSimulator::gain_upper_bound`] counts the region in bands of this many rows (one
/// summed-area look-up each, over the union of the band's rows' ranges).
const BOUND_BAND_ROWS: usize = 4;
/// The first certain-free code (distance 1).
const FREE: u8 = 4;
/// The largest distance stored.
const FREE_DISTANCE_MAX: u8 = u8::MAX - FREE + 1;
/// A beam in a certain-free cell at distance `d` from anything else jumps ahead `d − 2` cells
/// along its major axis (every cell it passes then is certain-free, so nothing to count) when
/// `d` is at least this; below, single steps are cheaper than the jump's divisions.
const JUMP_MIN_DISTANCE: u8 = 8;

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

/// Reusable buffers for simulated scans: the prepared map (one code byte per cell: its class or
/// free distance), padded by a ring of stopping cells so that beams need no bounds test; a scan
/// stamp byte per cell (the cells touched by the current scan hold the current stamp); and the
/// uncertain cells the scan touched. Allocates only when the grid grows. `Send`, no interior
/// mutability.
#[derive(Debug, Clone, Default)]
pub struct GainScratch {
    cells: Vec<u8>,
    /// A stamp byte rather than a bit: marking a cell is a plain store, not a read-modify-write
    /// the next cell's mark would have to wait for; and counting a scan's stamps is a vector scan.
    seen: Vec<u8>,
    /// Grid width + 2.
    padded_width: usize,
    stamp: u8,
    /// For touched uncertain cells: their index in `touched`.
    slot: Vec<u32>,
    touched: Vec<TouchedCell>,
    /// Summed-area table over the padded grid of the cells that are not certain (unknown, or
    /// `0 < p < 1`), `(pw + 1) × (ph + 1)`, for [`ScanSimulator::gain_upper_bound`].
    uncertain_sat: Vec<u32>,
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
            let d = |cells: &[u8], i: usize| free_distance(cells[i]);
            let rows = y0 + 1..=y1 + 1;
            let cols = x0 + 1..=x1 + 1;
            for py in rows.clone() {
                for i in cols.clone().map(|px| py * pw + px) {
                    if cells[i] >= FREE {
                        let n = d(cells, i - 1)
                            .min(d(cells, i - pw - 1))
                            .min(d(cells, i - pw))
                            .min(d(cells, i - pw + 1));
                        cells[i] = FREE + n.min(FREE_DISTANCE_MAX - 1);
                    }
                }
            }
            for py in rows.rev() {
                for i in cols.clone().rev().map(|px| py * pw + px) {
                    if cells[i] >= FREE {
                        let n = d(cells, i + 1)
                            .min(d(cells, i + pw + 1))
                            .min(d(cells, i + pw))
                            .min(d(cells, i + pw - 1));
                        cells[i] = cells[i].min(FREE + n.min(FREE_DISTANCE_MAX - 1));
                    }
                }
            }
        }
        if self.seen.len() != pw * ph {
            // Kept otherwise: no cell holds a stamp above the last one handed out.
            self.seen.clear();
            self.seen.resize(pw * ph, 0);
            self.stamp = 0;
        }
        let sat = &mut self.uncertain_sat;
        sat.clear();
        sat.resize((pw + 1) * (ph + 1), 0);
        for y in 0..ph {
            let mut row_sum = 0u32;
            for x in 0..pw {
                let c = cells[y * pw + x];
                row_sum += u32::from(c < FREE && c != STOP);
                sat[(y + 1) * (pw + 1) + x + 1] = sat[y * (pw + 1) + x + 1] + row_sum;
            }
        }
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
        self.scan(pose_in_map, sensor, |_| true).unwrap_or_default()
    }

    /// [`Self::scan_gain`], or `None` as soon as the scan is known not to be `worth` it: half-way
    /// through its beams the simulator bounds the gain from above (`ln 2` per cell the first half
    /// touched, plus [`Self::gain_upper_bound`]'s count for the second half's sector) and gives up
    /// if `worth(bound)` is false. `worth` must be monotone (true for a bound ⇒ true for any
    /// larger one); a `Some` result is exact whatever `worth` says of it.
    pub fn scan_gain_if(
        &mut self,
        pose_in_map: Pose2,
        sensor: &LaserConfig,
        worth: impl Fn(f64) -> bool,
    ) -> Option<ScanGain> {
        self.scan(pose_in_map, sensor, worth)
    }

    fn scan(
        &mut self,
        pose_in_map: Pose2,
        sensor: &LaserConfig,
        worth: impl Fn(f64) -> bool,
    ) -> Option<ScanGain> {
        let geometry = *self.grid.geometry();
        // The range maximum as a scan message carries it (`f32`), so that the simulated beams end
        // where a real `+inf` reading would be integrated.
        let range_max_m = f64::from(sensor.range_max_m as f32);
        if !pose_in_map.is_finite() || !range_max_m.is_finite() || range_max_m < 0.0 || geometry.is_empty() {
            return Some(ScanGain::default());
        }
        let origin = pose_in_map.position();
        let (angle_min_rad, angle_increment_rad) = (sensor.angle_min_rad(), sensor.angle_increment_rad());
        let origin_inside = geometry.contains(geometry.cell_of(origin));
        let half = sensor.beam_count / 2;
        let span_rest = angle_increment_rad
            * (sensor.beam_count.saturating_sub(1) - half.min(sensor.beam_count.saturating_sub(1))) as f64;
        let rest_bound = if half > 0 {
            let first_rest = pose_in_map.theta_rad + (angle_min_rad + half as f64 * angle_increment_rad);
            self.uncertain_cells_in_sector(pose_in_map.position(), first_rest, span_rest, range_max_m) as f64
                * LN_2
        } else {
            0.0
        };
        let scratch = &mut *self.scratch;
        let pw = scratch.padded_width;
        scratch.touched.clear();
        scratch.stamp = scratch.stamp.wrapping_add(1);
        if scratch.stamp == 0 {
            scratch.seen.fill(0);
            scratch.stamp = 1;
        }
        let (code, seen, stamp) = (&scratch.cells[..], &mut scratch.seen[..], scratch.stamp);
        let mut uncertain = Uncertain { slot: &mut scratch.slot, touched: &mut scratch.touched };
        // Every traversal is monotone in each axis, so its cells lie in the box of its first and
        // last cell: the union of these boxes, clamped to the padded grid, holds every stamp.
        // The cells stamped by this scan are the unknown cells it observed and the uncertain
        // ones it touched: stamps grow from 1 after each clear, so only this scan's cells hold
        // this stamp.
        let ph = geometry.height as usize + 2;
        let clamp = |c: CellIndex| {
            ((i64::from(c.x) + 1).clamp(0, pw as i64 - 1), (i64::from(c.y) + 1).clamp(0, ph as i64 - 1))
        };
        let (ox, oy) = clamp(geometry.cell_of(origin));
        let mut bounds = (ox, ox, oy, oy);
        let stamped = |seen: &[u8], (x0, x1, y0, y1): (i64, i64, i64, i64)| -> usize {
            let (x0, x1) = (x0 as usize, x1 as usize);
            (y0 as usize..=y1 as usize).map(|y| count_stamped(&seen[y * pw + x0..=y * pw + x1], stamp)).sum()
        };
        for i in 0..sensor.beam_count {
            if i == half && half > 0 && !worth(stamped(seen, bounds) as f64 * LN_2 + rest_bound) {
                return None;
            }
            let angle = pose_in_map.theta_rad + (angle_min_rad + i as f64 * angle_increment_rad);
            let end = WorldPoint::new(
                origin.x_m + range_max_m * angle.cos(),
                origin.y_m + range_max_m * angle.sin(),
            );
            if !end.is_finite() {
                continue;
            }
            if origin_inside {
                cast_beam(&geometry, code, seen, stamp, &mut uncertain, origin, end);
            } else {
                cast_beam_generic(&geometry, code, seen, stamp, &mut uncertain, origin, end);
            }
            let (ex, ey) = clamp(geometry.cell_of(end));
            let (x0, x1, y0, y1) = bounds;
            bounds = (x0.min(ex), x1.max(ex), y0.min(ey), y1.max(ey));
        }
        let unknown_cells = stamped(seen, bounds) - uncertain.touched.len();
        Some(self.finish(unknown_cells))
    }

    /// An upper bound on [`Self::expected_information_gain`] at `pose_in_map`, without casting
    /// a beam: `ln 2` per cell that is not certain (unknown, or `0 < p < 1`; each touched cell
    /// gains at most `ln 2`, certain cells nothing) among the cells the scan could touch — those
    /// within range, and for a field of view of at most 180° in the wedge of its beams, with two
    /// cells of margin. One summed-area look-up per band of four rows of the scan's box.
    pub fn gain_upper_bound(&self, pose_in_map: Pose2, sensor: &LaserConfig) -> f64 {
        let range_max_m = f64::from(sensor.range_max_m as f32);
        if !pose_in_map.is_finite() || !range_max_m.is_finite() || range_max_m < 0.0 {
            return 0.0;
        }
        let first = pose_in_map.theta_rad + sensor.angle_min_rad();
        let span = sensor.angle_increment_rad() * sensor.beam_count.saturating_sub(1) as f64;
        self.uncertain_cells_in_sector(pose_in_map.position(), first, span, range_max_m) as f64 * LN_2
    }

    /// The cells that are not certain within two cells of the sector from `origin` between the
    /// directions `first` and `first + span` out to `range_m` (a wedge if `span ≤ π`, else the
    /// disc).
    fn uncertain_cells_in_sector(&self, origin: WorldPoint, first: f64, span: f64, range_m: f64) -> i64 {
        let geometry = self.grid.geometry();
        if geometry.is_empty() {
            return 0;
        }
        let (pw, ph) = (self.scratch.padded_width, geometry.height as usize + 2);
        let res = geometry.resolution_m;
        // Padded cell units, origin of the scan at (ox, oy).
        let ox = (origin.x_m - geometry.origin.x_m) / res + 1.0;
        let oy = (origin.y_m - geometry.origin.y_m) / res + 1.0;
        let r = range_m / res + BOUND_MARGIN_CELLS;
        // The wedge as two half-planes `(u, v) · n ≥ 0` (inward normals of its bounding rays).
        let wedge = (span <= std::f64::consts::PI).then(|| {
            let (a, b) = (first + std::f64::consts::FRAC_PI_2, first + span - std::f64::consts::FRAC_PI_2);
            [(a.cos(), a.sin()), (b.cos(), b.sin())]
        });
        let (_, _, by0, by1) = sector_box(origin, first, span, range_m);
        let row_of = |y_m: f64, margin: f64| floor((y_m - geometry.origin.y_m) / res + 1.0 + margin);
        let y0 = row_of(by0, -BOUND_MARGIN_CELLS).clamp(0.0, ph as f64 - 1.0) as usize;
        let y1 = row_of(by1, BOUND_MARGIN_CELLS).clamp(0.0, ph as f64 - 1.0) as usize;
        // Summed-area table: sat[(y + 1) · (pw + 1) + x + 1] = cells in [0, x] × [0, y].
        let sat = &self.scratch.uncertain_sat;
        let at = |x: usize, y: usize| i64::from(sat[y * (pw + 1) + x]);
        let mut n = 0i64;
        let mut y = y0;
        'bands: while y <= y1 {
            // Rows y ..= y_end as one band: the union of their ranges is the band's range.
            let y_end = (y + BOUND_BAND_ROWS - 1).min(y1);
            let (v_lo, v_hi) = (y as f64 - oy, (y_end + 1) as f64 - oy);
            let band = (y, y_end);
            y = y_end + 1;
            let v_near = if v_lo <= 0.0 && v_hi >= 0.0 { 0.0 } else { v_lo.abs().min(v_hi.abs()) };
            if v_near > r {
                continue;
            }
            let w = (r * r - v_near * v_near).sqrt();
            let (mut u_lo, mut u_hi) = (-w, w);
            for (mx, my) in wedge.into_iter().flatten() {
                // Some point of the band with u·mx + v·my ≥ −margin; the most permissive v:
                let v = if my > 0.0 { v_hi } else { v_lo };
                let reach = -BOUND_MARGIN_CELLS - v * my;
                if mx.abs() < 1e-12 {
                    if reach > 0.0 {
                        continue 'bands;
                    }
                } else if mx > 0.0 {
                    u_lo = u_lo.max(reach / mx);
                } else {
                    u_hi = u_hi.min(reach / mx);
                }
            }
            if u_lo > u_hi {
                continue;
            }
            let x0 = floor(ox + u_lo).clamp(0.0, pw as f64 - 1.0) as usize;
            let x1 = floor(ox + u_hi).clamp(0.0, pw as f64 - 1.0) as usize;
            let (b0, b1) = band;
            n += at(x1 + 1, b1 + 1) - at(x0, b1 + 1) - at(x1 + 1, b0) + at(x0, b0);
        }
        n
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

/// The bounding box `(x0, x1, y0, y1)`, metres in the map frame, of the sector from `origin`
/// between the directions `first` and `first + span` out to `r`: the origin, the arc's ends, and
/// the arc's extreme points in ±x, ±y where the arc passes them.
fn sector_box(origin: WorldPoint, first: f64, span: f64, r: f64) -> (f64, f64, f64, f64) {
    let (ox, oy) = (origin.x_m, origin.y_m);
    if span >= std::f64::consts::TAU {
        return (ox - r, ox + r, oy - r, oy + r);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (ox, ox, oy, oy);
    let mut include = |a: f64| {
        let (x, y) = (ox + r * a.cos(), oy + r * a.sin());
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    };
    include(first);
    include(first + span);
    // The axis directions k · π/2 within [first, first + span].
    let mut k = (first / std::f64::consts::FRAC_PI_2).ceil();
    while k * std::f64::consts::FRAC_PI_2 <= first + span {
        include(k * std::f64::consts::FRAC_PI_2);
        k += 1.0;
    }
    (x0, x1, y0, y1)
}

/// How many bytes of `row` equal `stamp` (in blocks a byte counter cannot overflow, which
/// vectorises).
fn count_stamped(row: &[u8], stamp: u8) -> usize {
    row.chunks(255).map(|b| usize::from(b.iter().fold(0u8, |n, &s| n + u8::from(s == stamp)))).sum()
}

/// The uncertain cells one scan touched: what it adds to each, and for each touched cell (stamped
/// with the scan's stamp) its index in `touched`.
struct Uncertain<'s> {
    slot: &'s mut [u32],
    touched: &'s mut Vec<TouchedCell>,
}

/// One more simulated hit or miss on the uncertain cell at padded index `padded`.
fn touch_uncertain(seen: &mut [u8], stamp: u8, uncertain: &mut Uncertain<'_>, padded: usize, hit: bool) {
    if seen[padded] != stamp {
        seen[padded] = stamp;
        uncertain.slot[padded] = uncertain.touched.len() as u32;
        uncertain.touched.push(TouchedCell { padded: padded as u32, add_hits: 0, add_misses: 0 });
    }
    let t = &mut uncertain.touched[uncertain.slot[padded] as usize];
    if hit {
        t.add_hits = t.add_hits.saturating_add(1);
    } else {
        t.add_misses = t.add_misses.saturating_add(1);
    }
}

/// What a beam does in the cell at padded index `padded`, whatever its class: stamps or counts
/// it, and says whether the beam goes on. Kept out of the beam loop, whose registers it would
/// otherwise crowd.
#[inline(never)]
fn visit(code: &[u8], seen: &mut [u8], stamp: u8, uncertain: &mut Uncertain<'_>, padded: usize) -> bool {
    match code[padded] {
        UNKNOWN => {
            seen[padded] = stamp;
            true
        }
        UNCERTAIN_FREE => {
            touch_uncertain(seen, stamp, uncertain, padded, false);
            true
        }
        UNCERTAIN_OBSTACLE => {
            touch_uncertain(seen, stamp, uncertain, padded, true);
            false
        }
        STOP => false,
        _ => true,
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
    // t ≥ 0: adding ½ and truncating rounds to nearest (without a libm call).
    if t * T_ONE < T_NEVER as f64 { (t * T_ONE + 0.5) as u64 } else { T_NEVER }
}

/// Casts one simulated beam `origin → end` (the range-maximum point; `origin` inside the grid):
/// stamps the unknown cells it observes, counts what it adds to uncertain ones.
///
/// The traversal of `ReflectionGrid::integrate_beam` (Amanatides & Woo: from the origin's cell,
/// step into the neighbour across the next cell boundary the segment crosses, `x` first on a tie,
/// `|Δx| + |Δy|` steps in all) with the parameters of the boundary crossings in fixed point (2⁻⁵²,
/// the precision `f64` has near 1); stepping over padded indices, so the ring of `STOP` cells ends
/// a beam that leaves the grid, as does the first obstacle. Not inlined: on its own the loop keeps
/// every variable in a register.
#[inline(never)]
fn cast_beam(
    geometry: &GridGeometry,
    code: &[u8],
    seen: &mut [u8],
    stamp: u8,
    uncertain: &mut Uncertain<'_>,
    origin: WorldPoint,
    end: WorldPoint,
) {
    let res = geometry.resolution_m;
    let gx0 = (origin.x_m - geometry.origin.x_m) / res;
    let gy0 = (origin.y_m - geometry.origin.y_m) / res;
    let gx1 = (end.x_m - geometry.origin.x_m) / res;
    let gy1 = (end.y_m - geometry.origin.y_m) / res;
    let pw = geometry.width as isize + 2;
    let (dx, dy) = (gx1 - gx0, gy1 - gy0);
    let (cx, cy) = (floor(gx0) as i64, floor(gy0) as i64);
    let (ex, ey) = (floor(gx1) as i64, floor(gy1) as i64);
    let (step_x, t_max_x, t_delta_x) = axis(gx0, dx);
    let (step_y, t_max_y, t_delta_y) = axis(gy0, dy);
    let (mut tx, dtx, mut ty, dty) = (fixed(t_max_x), fixed(t_delta_x), fixed(t_max_y), fixed(t_delta_y));
    let (step_x, stride_y) = (step_x as isize, step_y as isize * pw);
    let mut idx = (cy as isize + 1) * pw + cx as isize + 1;
    let mut remaining = (ex - cx).unsigned_abs() + (ey - cy).unsigned_abs();
    loop {
        let i = idx as usize;
        let b = code[i];
        if b == UNKNOWN {
            seen[i] = stamp;
        } else if b >= FREE {
            let d = b - (FREE - 1);
            if d >= JUMP_MIN_DISTANCE && remaining > 0 {
                let (nx, ny) = free_jump(d, tx, ty, dtx, dty);
                if nx + ny >= remaining {
                    return; // the rest of the beam is certain-free
                }
                remaining -= nx + ny;
                tx = tx.saturating_add(nx * dtx);
                ty = ty.saturating_add(ny * dty);
                idx += nx as isize * step_x + ny as isize * stride_y;
                continue;
            }
        } else if !visit(code, seen, stamp, uncertain, i) {
            return;
        }
        if remaining == 0 {
            return;
        }
        remaining -= 1;
        let go_x = tx <= ty;
        tx = if go_x { tx + dtx } else { tx };
        ty = if go_x { ty } else { ty + dty };
        idx += if go_x { step_x } else { stride_y };
    }
}

/// The crossings a beam in a certain-free cell at free distance `d` can take at once, `(x, y)`:
/// every point of the segment up to `d − 2` major-axis cells beyond its next crossing lies within
/// chessboard distance `d − 1` of the cell, so in certain-free cells; take every crossing before
/// that parameter (exact in fixed point: the same state single steps would reach). Kept out of
/// the beam loop, whose registers its divisions would otherwise disturb.
#[inline(never)]
fn free_jump(d: u8, tx: u64, ty: u64, dtx: u64, dty: u64) -> (u64, u64) {
    let target = tx.min(ty).saturating_add(u64::from(d - 2).saturating_mul(dtx.min(dty)));
    let nx = if tx < target { (target - tx).div_ceil(dtx) } else { 0 };
    let ny = if ty < target { (target - ty).div_ceil(dty) } else { 0 };
    (nx, ny)
}

/// [`cast_beam`] through the generic [`traverse_segment`], for a sensor outside the grid.
fn cast_beam_generic(
    geometry: &GridGeometry,
    code: &[u8],
    seen: &mut [u8],
    stamp: u8,
    uncertain: &mut Uncertain<'_>,
    origin: WorldPoint,
    end: WorldPoint,
) {
    let pw = geometry.width as usize + 2;
    let mut entered = false;
    traverse_segment(geometry, origin, end, |crossing| {
        if geometry.flat_index(crossing.cell).is_none() {
            return if entered { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
        }
        entered = true;
        let padded = (crossing.cell.y as usize + 1) * pw + crossing.cell.x as usize + 1;
        if visit(code, seen, stamp, uncertain, padded) {
            ControlFlow::Continue(())
        } else {
            ControlFlow::Break(())
        }
    });
}

/// `f64::floor` for the values a traversal meets (finite, well inside the `i64` range), without
/// the libm call the baseline x86-64 target makes of it.
#[inline(always)]
fn floor(v: f64) -> f64 {
    let t = v as i64 as f64;
    if t > v { t - 1.0 } else { t }
}

/// Step direction, parameter of the first boundary crossing and parameter per cell along one axis,
/// exactly as in [`ReflectionGrid::integrate_beam`].
#[inline]
fn axis(start: f64, delta: f64) -> (i64, f64, f64) {
    if delta > 0.0 {
        (1, (floor(start) + 1.0 - start) / delta, 1.0 / delta)
    } else if delta < 0.0 {
        (-1, (start - floor(start)) / -delta, -1.0 / delta)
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
        // Origins off cell corners: at a corner which neighbour comes first is up to rounding,
        // and this traversal's fixed point rounds differently from `integrate_beam`'s floats.
        for pose in
            [Pose2::new(6.31, 4.47, 0.2), Pose2::new(0.213, -1.787, 1.0), Pose2::new(12.012, 8.993, -2.5)]
        {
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

    /// The entropy drop of a reference simulation of the scan: the generic traversal, counts
    /// added with `ReflectionGrid::set`, the whole grid's entropy before and after.
    fn reference_gain(grid: &ReflectionGrid, pose: Pose2, sensor: &LaserConfig) -> f64 {
        let geometry = *grid.geometry();
        let mut after = grid.clone();
        for i in 0..sensor.beam_count {
            let a = pose.theta_rad + (sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad());
            let r = f64::from(sensor.range_max_m as f32);
            let end = WorldPoint::new(pose.x_m + r * a.cos(), pose.y_m + r * a.sin());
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
        map_entropy_nats(grid) - map_entropy_nats(&after)
    }

    /// A grid of random cells: obstacles (certain and not), uncertain free cells, unknown and
    /// free cells, in proportions `weights` = (obstacle, uncertain, unknown, free), and a large
    /// certain-free block (where beams jump) if `free_block`.
    fn random_grid(seed: u64, weights: [u32; 4], free_block: bool) -> ReflectionGrid {
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 240, 200);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut grid = ReflectionGrid::new(geometry);
        let total: u32 = weights.iter().sum();
        for flat in 0..geometry.len() {
            let (x, y) = (flat % 240, flat / 240);
            let r = rng.random_range(0..total);
            let counts = if free_block && (40..200).contains(&x) && (40..160).contains(&y) {
                CellCounts { hits: 0, misses: 2 }
            } else if r < weights[0] {
                if rng.random_bool(0.5) {
                    CellCounts { hits: 3, misses: 0 }
                } else {
                    CellCounts { hits: 3, misses: 1 }
                }
            } else if r < weights[0] + weights[1] {
                let hits = rng.random_range(1..3);
                CellCounts { hits, misses: hits + rng.random_range(0..3) }
            } else if r < weights[0] + weights[1] + weights[2] {
                CellCounts::default()
            } else {
                CellCounts { hits: 0, misses: rng.random_range(1..4) }
            };
            grid.set(flat, counts);
        }
        grid
    }

    /// A pose in the grid whose cell is no obstacle.
    fn free_pose(grid: &ReflectionGrid, rng: &mut rand_chacha::ChaCha8Rng) -> Pose2 {
        let geometry = grid.geometry();
        loop {
            let pose = Pose2::new(
                rng.random_range(0.3..11.7),
                rng.random_range(0.3..9.7),
                rng.random_range(-3.2..3.2),
            );
            let at = grid.get(geometry.flat_index(geometry.cell_of(pose.position())).unwrap());
            if at.hits <= at.misses {
                return pose;
            }
        }
    }

    /// With obstacles (and jumps over free space), the gain equals the entropy drop of the
    /// reference simulation; the bound holds; one simulator serves many poses, across the wrap
    /// of its scan stamp.
    #[test]
    fn matches_a_reference_simulation_with_obstacles() {
        let sensor = LaserConfig::default();
        let narrow = LaserConfig { beam_count: 31, fov_deg: 60.0, ..LaserConfig::default() };
        let all_round =
            LaserConfig { beam_count: 360, fov_deg: 359.0, range_max_m: 3.0, ..LaserConfig::default() };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (seed, weights, block) in
            [(1, [1, 2, 18, 19], false), (2, [1, 1, 4, 60], true), (3, [0, 0, 1, 3], true)]
        {
            let grid = random_grid(seed, weights, block);
            let mut scratch = GainScratch::new();
            for k in 0..4 {
                let pose = free_pose(&grid, &mut rng);
                for s in [&sensor, &narrow, &all_round] {
                    let gain = simulate_scan_gain(&grid, pose, s, &mut scratch);
                    let expected = reference_gain(&grid, pose, s);
                    assert!(gain.gain_nats > 0.0, "grid {seed} pose {k}: {gain:?}");
                    assert!(
                        (gain.gain_nats - expected).abs() < 1e-6,
                        "grid {seed} pose {k}: {gain:?} vs {expected}"
                    );
                }
            }
            // 300 poses on one simulator (the stamp wraps after 255 scans) against fresh ones,
            // and the bound.
            let mut fresh = GainScratch::new();
            let mut reused = GainScratch::new();
            let mut simulator = ScanSimulator::new(&grid, &mut reused);
            for _ in 0..300 {
                let pose = free_pose(&grid, &mut rng);
                let s = [&sensor, &narrow, &all_round][rng.random_range(0..3)];
                let gain = simulator.scan_gain(pose, s);
                assert_eq!(gain, simulate_scan_gain(&grid, pose, s, &mut fresh), "pose {pose:?}");
                assert!(simulator.gain_upper_bound(pose, s) >= gain.gain_nats, "pose {pose:?}");
            }
        }
    }

    /// `scan_gain_if` gives up half-way only when told the bound is not worth it, and otherwise
    /// returns the exact gain; the bound it checks is at least the final gain.
    #[test]
    fn scan_gain_if_gives_up_only_below_the_threshold() {
        let grid = random_grid(5, [1, 2, 18, 19], true);
        let sensor = LaserConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut scratch = GainScratch::new();
        let mut simulator = ScanSimulator::new(&grid, &mut scratch);
        for _ in 0..20 {
            let pose = free_pose(&grid, &mut rng);
            let exact = simulator.scan_gain(pose, &sensor);
            assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| true), Some(exact));
            assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| false), None);
            let checked = std::cell::Cell::new(f64::NAN);
            let worth = |bound: f64| {
                checked.set(bound);
                bound >= exact.gain_nats
            };
            assert_eq!(simulator.scan_gain_if(pose, &sensor, worth), Some(exact), "pose {pose:?}");
            assert!(checked.get() >= exact.gain_nats, "half-way bound {} < {exact:?}", checked.get());
            // After giving up, the next scan is still exact.
            assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| false), None);
            assert_eq!(simulator.scan_gain(pose, &sensor), exact);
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
