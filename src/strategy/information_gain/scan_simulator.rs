//! Simulated scans on one state of the reflection grid (Holz et al. 2010, sec. 3.2): the reusable
//! buffers of the prepared map, the simulator that casts a scan's beams and sums its gain, and the
//! bound on a scan's gain it checks without casting.

use super::ScanGain;
use super::beam_cast::{cast_beam, cast_beam_generic, floor};
use super::cell_class::{
    FREE, FREE_DISTANCE_MAX, STOP, UNCERTAIN_FREE, UNCERTAIN_OBSTACLE, UNKNOWN, class_of, free_distance,
};
use super::entropy::cell_entropy_nats;
use crate::geometry::{LaserConfig, Pose2, WorldPoint};
use crate::grid::{CellCounts, CellIndex, ReflectionGrid};
use std::f64::consts::LN_2;

/// Margin, in cells, of the region [`ScanSimulator::gain_upper_bound`] counts: a traversal's
/// cells hold a point of the segment, and lie at most one cell off it where rounding decides.
const BOUND_MARGIN_CELLS: f64 = 2.0;
/// [`ScanSimulator::gain_upper_bound`] counts the region in bands of this many rows (one
/// summed-area look-up each, over the union of the band's rows' ranges).
const BOUND_BAND_ROWS: usize = 4;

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
                let src = counts.range(y * w + x0..y * w + x1 + 1);
                let dst = &mut cells[(y + 1) * pw + x0 + 1..=(y + 1) * pw + x1 + 1];
                for (d, c) in dst.iter_mut().zip(src) {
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
                let before = counts.at((padded / pw - 1) * w + padded % pw - 1);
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
pub(super) struct Uncertain<'s> {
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
pub(super) fn visit(
    code: &[u8],
    seen: &mut [u8],
    stamp: u8,
    uncertain: &mut Uncertain<'_>,
    padded: usize,
) -> bool {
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
