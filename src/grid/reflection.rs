//! The probabilistic reflection grid of Holz et al. 2010, sec. 2.1: every cell counts the beams
//! reflected in it (`#hits`) and the beams that passed through it (`#misses`); its reflection
//! probability is `#hits / (#hits + #misses)`, with the prior 0.5 for cells never observed.

use super::cell_counts::{CellCounts, CountCells};
use super::class_journal::{ClassChanges, ClassJournal};
use super::{GridGeometry, NEIGHBOURS_8, traverse_segment};
use crate::geometry::WorldPoint;
use std::ops::ControlFlow;

/// The reflection probability of a cell that no beam has touched (the paper's prior, sec. 2.1).
pub const UNKNOWN_PROBABILITY: f32 = 0.5;

/// Above this fraction of changed cells, [`ReflectionGrid::take_changes`] scans the mark array
/// (already in order) instead of sorting the change list.
const SCAN_INSTEAD_OF_SORT_DIVISOR: usize = 16;

/// The reflection grid: [`CellCounts`] over a [`GridGeometry`] (flat index `y · width + x`), held
/// in [`CountCells`] so that the cells no beam has reached take no memory,
/// with an O(1) count of observed cells and a record of the cells changed since the last
/// [`ReflectionGrid::take_changes`]. Grids are limited to `u32::MAX` cells (flat indices are sent
/// as `u32`).
#[derive(Debug, Clone)]
pub struct ReflectionGrid {
    geometry: GridGeometry,
    counts: CountCells,
    /// One bit per cell, set while the cell is observed (not unknown): a dense copy of what
    /// [`CellCounts::is_unknown`] says, 1 bit instead of 8 bytes, for the neighbour tests.
    known: Vec<u64>,
    observed_cells: usize,
    changed_mark: Vec<bool>,
    changed: Vec<u32>,
    track_changes: bool,
    /// The cells whose class may have changed, when enabled ([`Self::enable_class_journal`]).
    class_journal: Option<ClassJournal>,
    /// Inclusive `(min_x, min_y, max_x, max_y)` of every cell ever observed (a superset where
    /// cells were set back to unknown).
    observed_bounds: Option<(i64, i64, i64, i64)>,
}

impl ReflectionGrid {
    /// An all-unknown grid that does not record changes ([`Self::take_changes`] stays empty):
    /// what the nodes use, since recording costs time on every traversed cell.
    pub fn new(geometry: GridGeometry) -> Self {
        Self {
            geometry,
            counts: CountCells::new(geometry.len()),
            known: vec![0; geometry.len().div_ceil(64)],
            observed_cells: 0,
            changed_mark: Vec::new(),
            changed: Vec::new(),
            track_changes: false,
            class_journal: None,
            observed_bounds: None,
        }
    }

    /// An all-unknown grid that records every changed cell for [`Self::take_changes`].
    pub fn with_change_tracking(geometry: GridGeometry) -> Self {
        Self { changed_mark: vec![false; geometry.len()], track_changes: true, ..Self::new(geometry) }
    }

    /// From now on, notes every cell whose class (unknown, or its reflection probability against
    /// any threshold) may change, for [`Self::take_class_changes`]: what incremental map products
    /// follow. Costs one test per traversed cell. Past `limit_cells` noted cells the journal
    /// overflows (see [`ClassChanges::Overflowed`]); the limit is kept from the first call.
    pub fn enable_class_journal(&mut self, limit_cells: usize) {
        if self.class_journal.is_none() {
            self.class_journal = Some(ClassJournal::new(self.counts.len(), limit_cells));
        }
    }

    /// Drops the class journal and what it holds (a grid whose changes nobody reads any more).
    pub fn disable_class_journal(&mut self) {
        self.class_journal = None;
    }

    /// Moves into `out` the cells noted since the previous call (each once, in no particular
    /// order) and empties the journal; see [`ClassChanges`] for what it says. `out` is empty
    /// unless the cells are [`ClassChanges::Listed`].
    pub fn take_class_changes(&mut self, out: &mut Vec<u32>) -> ClassChanges {
        match &mut self.class_journal {
            Some(journal) => journal.take(out),
            None => {
                out.clear();
                ClassChanges::NotJournaled
            }
        }
    }

    /// Where the grid lies in the map frame.
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// All counts, by flat index.
    pub fn counts(&self) -> &CountCells {
        &self.counts
    }

    /// The counts of cell `flat` (unknown counts outside the grid).
    pub fn get(&self, flat: usize) -> CellCounts {
        self.counts.get(flat).unwrap_or_default()
    }

    /// Overwrites the counts of cell `flat` (applying a received map update) and records the cell
    /// as changed if its counts differ. Returns `false`, changing nothing, if `flat` is outside
    /// the grid.
    pub fn set(&mut self, flat: usize, counts: CellCounts) -> bool {
        let Some(old) = self.counts.get(flat) else {
            return false;
        };
        if old != counts {
            self.counts.set(flat, counts);
            match (old.is_unknown(), counts.is_unknown()) {
                (true, false) => {
                    self.observed_cells += 1;
                    self.mark_known(flat, true);
                }
                (false, true) => {
                    self.observed_cells -= 1;
                    self.mark_known(flat, false);
                }
                _ => {}
            }
            self.record_change(flat);
            if let Some(journal) = &mut self.class_journal {
                journal.note(flat);
            }
            if !counts.is_unknown() {
                let w = self.geometry.width as usize;
                let (x, y) = ((flat % w) as i64, (flat / w) as i64);
                self.include_in_bounds(x, y);
            }
        }
        true
    }

    /// Every cell back to unknown, the observed bounds kept (a superset, as after retractions):
    /// the start of a rebuild. The class journal and the change record note every cell that was
    /// observed (the cells the rebuild does not observe again change class).
    pub fn clear_observations(&mut self) {
        for i in 0..self.known.len() {
            let mut bits = self.known[i];
            while bits != 0 {
                let flat = i * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if let Some(journal) = &mut self.class_journal {
                    journal.note(flat);
                }
                self.record_change(flat);
            }
        }
        self.known.fill(0);
        self.counts.fill_allocated();
        self.observed_cells = 0;
    }

    /// One bit per cell, set while the cell is observed: bit `flat % 64` of word `flat / 64` is
    /// `!self.is_unknown(flat)` (the bits past the last cell are 0).
    pub fn known_words(&self) -> &[u64] {
        &self.known
    }

    /// Whether cell `flat` is unknown (also `true` outside the grid).
    pub fn is_unknown(&self, flat: usize) -> bool {
        flat >= self.counts.len() || !self.is_known(flat)
    }

    /// The reflection probability of cell `flat` ([`UNKNOWN_PROBABILITY`] outside the grid).
    pub fn probability(&self, flat: usize) -> f32 {
        self.get(flat).probability()
    }

    /// How many cells have been touched by at least one beam (or set to non-zero counts).
    pub fn observed_cells(&self) -> usize {
        self.observed_cells
    }

    /// Whether any of the 8 neighbours of `flat` that lie inside the grid is unknown (cells
    /// outside the grid do not count; `false` for `flat` outside the grid).
    pub fn has_unknown_neighbour(&self, flat: usize) -> bool {
        if flat >= self.counts.len() {
            return false;
        }
        let width = self.geometry.width as usize;
        let height = self.geometry.height as usize;
        let x = flat % width;
        let y = flat / width;
        if x > 0 && y > 0 && x + 1 < width && y + 1 < height {
            // Interior cell: all eight neighbours exist; flat ± offsets stay in range.
            let w = width as isize;
            return NEIGHBOURS_8.iter().any(|&(dx, dy)| {
                let n = (flat as isize + dy as isize * w + dx as isize) as usize;
                !self.is_known(n)
            });
        }
        NEIGHBOURS_8.iter().any(|&(dx, dy)| {
            let nx = x as isize + dx as isize;
            let ny = y as isize + dy as isize;
            nx >= 0
                && ny >= 0
                && (nx as usize) < width
                && (ny as usize) < height
                && !self.is_known(ny as usize * width + nx as usize)
        })
    }

    /// Whether in-grid cell `flat` has been observed, from the dense bitset (the counts are
    /// chunked; this is what the frontier test reads eight times per reachable cell).
    #[inline(always)]
    fn is_known(&self, flat: usize) -> bool {
        self.known[flat >> 6] >> (flat & 63) & 1 == 1
    }

    #[inline(always)]
    fn mark_known(&mut self, flat: usize, known: bool) {
        let (word, bit) = (&mut self.known[flat >> 6], 1u64 << (flat & 63));
        if known { *word |= bit } else { *word &= !bit }
    }

    /// Integrates one range beam from the sensor at `origin` to `end`: every cell the segment
    /// passes through before the cell of `end` gets a miss; the cell of `end` gets a hit if the
    /// beam was reflected there (`is_return`), a miss otherwise (a max-range reading). Cells
    /// outside the grid are skipped; the traversal stops once the beam leaves the grid.
    pub fn integrate_beam(&mut self, origin: WorldPoint, end: WorldPoint, is_return: bool) {
        self.beam::<false>(origin, end, is_return);
    }

    /// Takes back exactly what [`Self::integrate_beam`] with the same arguments added (counts are
    /// integers, so a retracted beam leaves no trace): how a map replica moves a scan to a
    /// corrected pose after a loop closure.
    pub fn retract_beam(&mut self, origin: WorldPoint, end: WorldPoint, is_return: bool) {
        self.beam::<true>(origin, end, is_return);
    }

    fn beam<const RETRACT: bool>(&mut self, origin: WorldPoint, end: WorldPoint, is_return: bool) {
        let g = self.geometry;
        let res = g.resolution_m;
        let gx0 = (origin.x_m - g.origin.x_m) / res;
        let gy0 = (origin.y_m - g.origin.y_m) / res;
        let gx1 = (end.x_m - g.origin.x_m) / res;
        let gy1 = (end.y_m - g.origin.y_m) / res;
        let (w, h) = (i64::from(g.width), i64::from(g.height));
        let inside = |x: f64, y: f64| x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64;
        if !(gx1.is_finite() && gy1.is_finite() && inside(gx0, gy0)) {
            // Rare: the sensor outside the grid (or non-finite input). The generic traversal
            // handles entering the grid from outside.
            self.integrate_beam_generic::<RETRACT>(origin, end, is_return);
            return;
        }
        // The same Amanatides & Woo traversal as `traverse_segment`, specialised: flat-index
        // stepping, no callback, stop on leaving the grid (it is convex: no coming back).
        let (dx, dy) = (gx1 - gx0, gy1 - gy0);
        let (mut cx, mut cy) = (gx0.floor() as i64, gy0.floor() as i64);
        let (ex, ey) = (gx1.floor() as i64, gy1.floor() as i64);
        let (step_x, mut t_max_x, t_delta_x) = axis(gx0, dx);
        let (step_y, mut t_max_y, t_delta_y) = axis(gy0, dy);
        let stride_y = step_y * w;
        let mut flat = cy * w + cx;
        let steps = (ex - cx).abs() + (ey - cy).abs();
        // The traversal is monotonic in each axis: its cells lie in the box of its first cell and
        // its end cell clamped to the grid.
        self.include_in_bounds(cx, cy);
        self.include_in_bounds(ex.clamp(0, w - 1), ey.clamp(0, h - 1));
        for _ in 0..steps {
            self.add_observation::<RETRACT>(flat as usize, false);
            if t_max_x <= t_max_y {
                t_max_x += t_delta_x;
                cx += step_x;
                if cx < 0 || cx >= w {
                    return;
                }
                flat += step_x;
            } else {
                t_max_y += t_delta_y;
                cy += step_y;
                if cy < 0 || cy >= h {
                    return;
                }
                flat += stride_y;
            }
        }
        self.add_observation::<RETRACT>(flat as usize, is_return && cx == ex && cy == ey);
    }

    /// [`Self::integrate_beam`] through the generic [`traverse_segment`].
    pub(super) fn integrate_beam_generic<const RETRACT: bool>(
        &mut self,
        origin: WorldPoint,
        end: WorldPoint,
        is_return: bool,
    ) {
        let geometry = self.geometry;
        let end_cell = geometry.cell_of(end);
        let mut entered = false;
        traverse_segment(&geometry, origin, end, |crossing| {
            let Some(flat) = geometry.flat_index(crossing.cell) else {
                // The grid is convex: once left, the segment cannot come back.
                return if entered { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
            };
            entered = true;
            self.include_in_bounds(i64::from(crossing.cell.x), i64::from(crossing.cell.y));
            let hit = is_return && crossing.cell == end_cell;
            self.add_observation::<RETRACT>(flat, hit);
            ControlFlow::Continue(())
        });
    }

    /// The flat indices changed since the previous call, each once, in ascending order; resets
    /// the record. Amortised O(changes) (or O(cells) by a scan when most of the grid changed).
    pub fn take_changes(&mut self) -> Vec<u32> {
        let mut changes = std::mem::take(&mut self.changed);
        if changes.len() > self.counts.len() / SCAN_INSTEAD_OF_SORT_DIVISOR {
            changes.clear();
            for (flat, mark) in self.changed_mark.iter_mut().enumerate() {
                if *mark {
                    *mark = false;
                    changes.push(flat as u32);
                }
            }
        } else {
            changes.sort_unstable();
            for &flat in &changes {
                self.changed_mark[flat as usize] = false;
            }
        }
        changes
    }

    /// One more hit or miss on an in-grid cell (with `RETRACT`, one fewer).
    #[inline(always)]
    fn add_observation<const RETRACT: bool>(&mut self, flat: usize, hit: bool) {
        let (old, cell) = self.counts.update(flat, |cell| {
            let count = if hit { &mut cell.hits } else { &mut cell.misses };
            *count = if RETRACT { count.saturating_sub(1) } else { count.saturating_add(1) };
        });
        let was_unknown = old.is_unknown();
        let class_may_change = if RETRACT {
            if !was_unknown && cell.is_unknown() {
                self.observed_cells -= 1;
                self.mark_known(flat, false);
            }
            hit || cell.hits > 0 || cell.is_unknown()
        } else {
            if was_unknown {
                self.observed_cells += 1;
                self.mark_known(flat, true);
            }
            // A miss on a known cell without hits keeps its probability at 0: no class change.
            was_unknown || cell.hits > 0
        };
        if class_may_change && let Some(journal) = &mut self.class_journal {
            journal.note(flat);
        }
        self.record_change(flat);
    }

    /// The smallest box of cells `(min_x, min_y, max_x, max_y)`, inclusive, that holds every cell
    /// ever observed; `None` while nothing is.
    pub fn observed_bounds(&self) -> Option<(usize, usize, usize, usize)> {
        self.observed_bounds.map(|(a, b, c, d)| (a as usize, b as usize, c as usize, d as usize))
    }

    #[inline]
    fn include_in_bounds(&mut self, x: i64, y: i64) {
        self.observed_bounds = Some(match self.observed_bounds {
            None => (x, y, x, y),
            Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
        });
    }

    #[inline]
    fn record_change(&mut self, flat: usize) {
        if !self.track_changes {
            return;
        }
        let mark = &mut self.changed_mark[flat];
        if !*mark {
            *mark = true;
            self.changed.push(flat as u32);
        }
    }
}

/// Step direction, parameter of the first boundary crossing and parameter per cell along one axis,
/// exactly as in [`traverse_segment`].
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

/// Builds a grid (resolution `resolution_m`, origin 0) from an ASCII picture whose first line is
/// the top row: `#` occupied (5 hits), `.` free (5 misses), `?` unknown.
#[cfg(test)]
pub(crate) fn grid_from_picture(rows: &[&str], resolution_m: f64) -> ReflectionGrid {
    let height = rows.len() as u32;
    let width = rows.first().map_or(0, |r| r.len()) as u32;
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), resolution_m, width, height);
    let mut grid = ReflectionGrid::new(geometry);
    for (row, line) in rows.iter().enumerate() {
        assert_eq!(line.len(), width as usize, "ragged picture");
        let y = height as usize - 1 - row;
        for (x, c) in line.bytes().enumerate() {
            let counts = match c {
                b'#' => CellCounts { hits: 5, misses: 0 },
                b'.' => CellCounts { hits: 0, misses: 5 },
                b'?' => CellCounts::default(),
                other => panic!("unexpected picture character {:?}", other as char),
            };
            assert!(grid.set(y * width as usize + x, counts));
        }
    }
    grid.take_changes();
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_grid(width: u32, height: u32) -> ReflectionGrid {
        ReflectionGrid::with_change_tracking(GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, width, height))
    }

    #[test]
    fn beam_counts_misses_along_the_ray_and_a_hit_at_the_end() {
        let mut g = unit_grid(10, 5);
        g.integrate_beam(WorldPoint::new(0.5, 2.5), WorldPoint::new(4.5, 2.5), true);
        for x in 0..4 {
            assert_eq!(g.get(2 * 10 + x), CellCounts { hits: 0, misses: 1 }, "x = {x}");
        }
        assert_eq!(g.get(2 * 10 + 4), CellCounts { hits: 1, misses: 0 });
        assert!(g.is_unknown(2 * 10 + 5));
        assert!(g.is_unknown(10 + 2));
        assert_eq!(g.observed_cells(), 5);
        assert_eq!(g.take_changes(), vec![20, 21, 22, 23, 24]);

        g.integrate_beam(WorldPoint::new(0.5, 2.5), WorldPoint::new(2.5, 2.5), true);
        assert_eq!(g.get(21), CellCounts { hits: 0, misses: 2 });
        assert_eq!(g.get(22), CellCounts { hits: 1, misses: 1 });
        assert_eq!(g.observed_cells(), 5);
    }

    #[test]
    fn max_range_beam_gives_no_hit() {
        let mut g = unit_grid(10, 10);
        g.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(3.5, 3.5), false);
        let changes = g.take_changes();
        assert_eq!(changes.len(), 7, "diagonal through corners visits 2·3 + 1 cells");
        assert!(changes.iter().all(|&f| g.get(f as usize).hits == 0 && g.get(f as usize).misses == 1));
        assert_eq!(g.get(3 * 10 + 3), CellCounts { hits: 0, misses: 1 });
    }

    #[test]
    fn beam_leaving_and_entering_the_grid_only_touches_inside_cells() {
        let mut g = unit_grid(4, 1);
        g.integrate_beam(WorldPoint::new(-2.5, 0.5), WorldPoint::new(9.5, 0.5), true);
        assert_eq!(g.take_changes(), vec![0, 1, 2, 3]);
        assert!((0..4).all(|f| g.get(f) == CellCounts { hits: 0, misses: 1 }));
    }

    #[test]
    fn probability_values() {
        assert_eq!(CellCounts::default().probability(), UNKNOWN_PROBABILITY);
        assert_eq!(CellCounts { hits: 1, misses: 3 }.probability(), 0.25);
        assert_eq!(CellCounts { hits: 0, misses: 7 }.probability(), 0.0);
        assert_eq!(CellCounts { hits: 4, misses: 0 }.probability(), 1.0);
        assert_eq!(CellCounts { hits: u32::MAX, misses: u32::MAX }.probability(), 0.5);
        let g = unit_grid(2, 2);
        assert_eq!(g.probability(3), UNKNOWN_PROBABILITY);
        assert_eq!(g.probability(99), UNKNOWN_PROBABILITY);
    }

    #[test]
    fn take_changes_is_deduplicated_ascending_and_resets() {
        let mut g = unit_grid(10, 10);
        g.integrate_beam(WorldPoint::new(5.5, 5.5), WorldPoint::new(1.5, 5.5), true);
        g.integrate_beam(WorldPoint::new(5.5, 5.5), WorldPoint::new(5.5, 2.5), true);
        assert!(g.set(99, CellCounts { hits: 2, misses: 0 }));
        assert!(g.set(0, CellCounts::default()), "no change: not recorded");
        assert!(!g.set(100, CellCounts { hits: 1, misses: 0 }));
        assert_eq!(g.take_changes(), vec![25, 35, 45, 51, 52, 53, 54, 55, 99]);
        assert!(g.take_changes().is_empty());
        g.integrate_beam(WorldPoint::new(5.5, 5.5), WorldPoint::new(5.5, 5.5), true);
        assert_eq!(g.take_changes(), vec![55]);
    }

    #[test]
    fn take_changes_scan_path_matches_sort_path() {
        // 6 changes: more than 1/16 of 16 cells (scan), fewer than 1/16 of 4096 cells (sort).
        for side in [4, 64] {
            let mut g = unit_grid(side, side);
            for flat in [15usize, 3, 7, 0, 3, 9, 2, 15] {
                let old = g.get(flat);
                g.set(flat, CellCounts { hits: old.hits + 1, misses: 0 });
            }
            assert_eq!(g.take_changes(), vec![0, 2, 3, 7, 9, 15], "side {side}");
            assert!(g.take_changes().is_empty());
        }
    }

    #[test]
    fn set_keeps_the_observed_counter() {
        let mut g = unit_grid(3, 3);
        g.set(4, CellCounts { hits: 1, misses: 0 });
        g.set(4, CellCounts { hits: 2, misses: 1 });
        g.set(5, CellCounts { hits: 0, misses: 1 });
        assert_eq!(g.observed_cells(), 2);
        g.set(4, CellCounts::default());
        assert_eq!(g.observed_cells(), 1);
    }

    #[test]
    fn counts_saturate() {
        let mut g = unit_grid(3, 1);
        g.set(0, CellCounts { hits: u32::MAX, misses: u32::MAX - 1 });
        g.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(0.6, 0.5), true);
        g.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(0.6, 0.5), false);
        g.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(0.6, 0.5), false);
        assert_eq!(g.get(0), CellCounts { hits: u32::MAX, misses: u32::MAX });
    }

    #[test]
    fn unknown_neighbours_at_grid_edges() {
        let picture = ["...?", "....", "...."];
        let g = grid_from_picture(&picture, 1.0);
        // Rows bottom-up: y = 0 is "....", y = 2 is "...?"; the unknown cell is (3, 2) = flat 11.
        assert!(!g.has_unknown_neighbour(0), "corner: outside cells are not unknown");
        assert!(!g.has_unknown_neighbour(4), "left edge");
        assert!(g.has_unknown_neighbour(10), "top edge next to the unknown corner");
        assert!(g.has_unknown_neighbour(7), "right edge below it");
        assert!(g.has_unknown_neighbour(6), "interior, diagonal to it");
        assert!(!g.has_unknown_neighbour(5), "interior, two cells away");
        assert!(!g.has_unknown_neighbour(11), "the unknown cell itself has known neighbours");
        assert!(!g.has_unknown_neighbour(12), "outside the grid");
        let single = grid_from_picture(&["."], 1.0);
        assert!(!single.has_unknown_neighbour(0));
        let column = grid_from_picture(&["?", ".", "."], 1.0);
        assert!(column.has_unknown_neighbour(1));
        assert!(!column.has_unknown_neighbour(0));
    }
}
