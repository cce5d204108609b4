//! [`FrontierCandidates`]: the traversable cells with an unknown neighbour (Holz et al. 2010,
//! eq. 2, before reachability), kept up to date where the map changed. The frontier set is these
//! cells less the unreachable ones, so a plan no longer tests every reachable cell's eight
//! neighbours (issue 16).

use super::{ReflectionGrid, TraversabilityMap};

/// The cells that are traversable and have an unknown cell in their 8-neighbourhood.
#[derive(Debug, Clone, Default)]
pub struct FrontierCandidates {
    /// One bit per cell: a candidate.
    member: Vec<u64>,
    /// Every candidate, and possibly cells that were candidates since the last compaction.
    cells: Vec<u32>,
    /// One bit per cell: in `cells` (so a cell is listed once).
    listed: Vec<u64>,
    /// How many bits of `member` are set.
    members: usize,
}

impl FrontierCandidates {
    /// Recomputes the candidates from scratch: every traversable cell with an unknown neighbour.
    pub fn compute(&mut self, grid: &ReflectionGrid, traversability: &TraversabilityMap) {
        let n = grid.counts().len();
        self.member.clear();
        self.member.resize(n.div_ceil(64), 0);
        self.listed.clear();
        self.listed.resize(n.div_ceil(64), 0);
        self.cells.clear();
        self.members = 0;
        // Every traversable cell is observed, so it lies in the observed box.
        let Some((x0, y0, x1, y1)) = grid.observed_bounds() else { return };
        let width = grid.geometry().width as usize;
        for y in y0..=y1 {
            for flat in y * width + x0..=y * width + x1 {
                if traversability.is_traversable(flat) {
                    self.refresh(grid, traversability, flat);
                }
            }
        }
    }

    /// Re-tests the cells whose traversability may have changed (`traversable_changed`) and the
    /// cells whose class may have changed with their eight neighbours (`class_changed`, from
    /// [`ReflectionGrid::take_class_changes`]): every cell whose candidacy can have changed.
    pub fn update(
        &mut self,
        grid: &ReflectionGrid,
        traversability: &TraversabilityMap,
        class_changed: &[u32],
        traversable_changed: &[u32],
    ) {
        let n = grid.counts().len();
        if self.member.len() != n.div_ceil(64) {
            self.compute(grid, traversability);
            return;
        }
        for &flat in traversable_changed {
            self.refresh(grid, traversability, flat as usize);
        }
        let geometry = grid.geometry();
        for &flat in class_changed {
            let c = geometry.cell_at(flat as usize);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(f) = geometry.flat_index(c.offset(dx, dy)) {
                        self.refresh(grid, traversability, f);
                    }
                }
            }
        }
        if self.cells.len() > 64 && self.cells.len() > 2 * self.members {
            self.compact();
        }
    }

    /// Whether `flat` is a candidate.
    pub fn contains(&self, flat: usize) -> bool {
        bit(&self.member, flat)
    }

    /// The candidates, in no particular order.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.cells.iter().copied().filter(|&f| bit(&self.member, f as usize))
    }

    /// How many cells are candidates.
    pub fn len(&self) -> usize {
        self.members
    }

    pub fn is_empty(&self) -> bool {
        self.members == 0
    }

    /// Drops the listed cells that are no longer candidates.
    fn compact(&mut self) {
        let Self { member, cells, listed, .. } = self;
        cells.retain(|&f| {
            let keep = bit(member, f as usize);
            if !keep {
                set_bit(listed, f as usize, false);
            }
            keep
        });
    }

    fn refresh(&mut self, grid: &ReflectionGrid, traversability: &TraversabilityMap, flat: usize) {
        let candidate = traversability.is_traversable(flat) && grid.has_unknown_neighbour(flat);
        if bit(&self.member, flat) != candidate {
            set_bit(&mut self.member, flat, candidate);
            if candidate { self.members += 1 } else { self.members -= 1 }
        }
        if candidate && !bit(&self.listed, flat) {
            set_bit(&mut self.listed, flat, true);
            self.cells.push(flat as u32);
        }
    }
}

#[inline]
fn bit(bits: &[u64], flat: usize) -> bool {
    bits.get(flat >> 6).is_some_and(|w| w >> (flat & 63) & 1 == 1)
}

#[inline]
fn set_bit(bits: &mut [u64], flat: usize, value: bool) {
    if let Some(w) = bits.get_mut(flat >> 6) {
        let b = 1u64 << (flat & 63);
        if value { *w |= b } else { *w &= !b }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::{CellCounts, GridGeometry, TraversabilityParams};

    const FREE: CellCounts = CellCounts { hits: 0, misses: 2 };
    const PARAMS: TraversabilityParams = TraversabilityParams { p_free: 0.25, clearance_m: 0.0 };

    /// A `width × height` grid whose cells in `free` (x, y ranges) are observed free.
    fn grid_with(
        width: u32,
        height: u32,
        free: (std::ops::Range<usize>, std::ops::Range<usize>),
    ) -> ReflectionGrid {
        let mut grid = ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, width, height));
        for y in free.1.clone() {
            for x in free.0.clone() {
                grid.set(y * width as usize + x, FREE);
            }
        }
        grid
    }

    /// Candidacy by its definition: traversable (here: observed free) with an unknown cell among
    /// the eight neighbours inside the grid.
    fn brute_force(grid: &ReflectionGrid, width: usize, height: usize) -> Vec<bool> {
        let free = |x: i64, y: i64| {
            (0..width as i64).contains(&x)
                && (0..height as i64).contains(&y)
                && grid.get(y as usize * width + x as usize) == FREE
        };
        let unknown = |x: i64, y: i64| {
            (0..width as i64).contains(&x)
                && (0..height as i64).contains(&y)
                && grid.get(y as usize * width + x as usize).is_unknown()
        };
        (0..width * height)
            .map(|f| {
                let (x, y) = ((f % width) as i64, (f / width) as i64);
                free(x, y) && (-1..=1).any(|dy| (-1..=1).any(|dx| unknown(x + dx, y + dy)))
            })
            .collect()
    }

    fn assert_matches(c: &FrontierCandidates, grid: &ReflectionGrid, width: usize, height: usize) {
        let want = brute_force(grid, width, height);
        for (flat, &w) in want.iter().enumerate() {
            assert_eq!(c.contains(flat), w, "cell {flat}");
        }
        let count = want.iter().filter(|&&w| w).count();
        assert_eq!((c.len(), c.is_empty()), (count, count == 0));
        let mut listed: Vec<u32> = c.iter().collect();
        listed.sort_unstable();
        assert_eq!(listed.len(), count);
        assert!(listed.iter().all(|&f| want[f as usize]));
    }

    #[test]
    fn the_border_of_a_free_block_is_the_candidate_set_and_an_unseen_grid_has_none() {
        let unseen = grid_with(12, 9, (0..0, 0..0));
        let mut t = TraversabilityMap::default();
        t.compute(&unseen, &PARAMS);
        let mut c = FrontierCandidates::default();
        c.compute(&unseen, &t);
        assert_matches(&c, &unseen, 12, 9);
        assert!(c.is_empty() && !c.contains(0) && !c.contains(12 * 9 + 5), "outside the grid too");

        // A 6 × 4 free block: its 16 border cells, with the grid's edge counting as no neighbour.
        let grid = grid_with(12, 9, (2..8, 3..7));
        t.compute(&grid, &PARAMS);
        c.compute(&grid, &t);
        assert_matches(&c, &grid, 12, 9);
        assert_eq!(c.len(), 16);
        assert!(c.contains(3 * 12 + 2) && !c.contains(4 * 12 + 3), "a corner is, the inside is not");
    }

    #[test]
    fn an_update_on_a_grid_of_another_size_is_a_full_computation() {
        let small = grid_with(10, 10, (1..5, 1..5));
        let mut t = TraversabilityMap::default();
        t.compute(&small, &PARAMS);
        let mut c = FrontierCandidates::default();
        c.compute(&small, &t);
        assert_matches(&c, &small, 10, 10);
        let large = grid_with(14, 11, (6..12, 2..9));
        t.compute(&large, &PARAMS);
        c.update(&large, &t, &[], &[]);
        assert_matches(&c, &large, 14, 11);
    }

    /// Sees every unknown cell of `grid` as free and updates `c` and `t` with what changed, as
    /// the explorer does: the cells whose class changed and those whose traversability did.
    fn see_everything_free(grid: &mut ReflectionGrid, t: &mut TraversabilityMap, c: &mut FrontierCandidates) {
        let n = grid.counts().len();
        let was: Vec<bool> = (0..n).map(|f| t.is_traversable(f)).collect();
        let mut class_changed = Vec::new();
        for f in 0..n {
            if grid.get(f).is_unknown() {
                grid.set(f, FREE);
                class_changed.push(f as u32);
            }
        }
        t.compute(grid, &PARAMS);
        let traversable_changed: Vec<u32> =
            (0..n).filter(|&f| t.is_traversable(f) != was[f]).map(|f| f as u32).collect();
        c.update(grid, t, &class_changed, &traversable_changed);
    }

    /// Cells that stop being candidates stay listed until the list holds more than 64 cells and
    /// more than twice the candidates; then the list is compacted to the candidates.
    #[test]
    fn the_list_is_compacted_once_most_of_it_is_stale() {
        let (w, h) = (40usize, 40usize);
        let mut grid = grid_with(w as u32, h as u32, (5..35, 5..35));
        let mut t = TraversabilityMap::default();
        t.compute(&grid, &PARAMS);
        let mut c = FrontierCandidates::default();
        c.compute(&grid, &t);
        assert_eq!(c.len(), 116, "the 30 × 30 block's border");
        // No unknown cell is left, so no candidate.
        see_everything_free(&mut grid, &mut t, &mut c);
        assert_matches(&c, &grid, w, h);
        assert!(c.is_empty());
        assert_eq!(c.cells.len(), 0, "116 stale cells listed, none a candidate: compacted");

        // A few stale cells (at most 64) stay listed.
        let mut grid = grid_with(w as u32, h as u32, (5..15, 5..15));
        t.compute(&grid, &PARAMS);
        c.compute(&grid, &t);
        assert_eq!(c.len(), 36);
        see_everything_free(&mut grid, &mut t, &mut c);
        assert!(c.is_empty());
        assert_eq!(c.cells.len(), 36, "below the 64 cells that make compaction worth it");
    }
}
