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
        // The cell at (x, y), if inside the grid.
        let at = |x: i64, y: i64| {
            ((0..width as i64).contains(&x) && (0..height as i64).contains(&y))
                .then(|| grid.get(y as usize * width + x as usize))
        };
        let free = |x: i64, y: i64| at(x, y) == Some(FREE);
        let unknown = |x: i64, y: i64| at(x, y).is_some_and(|c| c.is_unknown());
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

    /// Sets `cells` of `grid` to `counts` and updates `t` and `c` with what changed, as the
    /// explorer does: the cells whose class changed and those whose traversability did.
    fn set_and_update(
        grid: &mut ReflectionGrid,
        t: &mut TraversabilityMap,
        c: &mut FrontierCandidates,
        cells: &[usize],
        counts: CellCounts,
    ) {
        let n = grid.counts().len();
        let was: Vec<bool> = (0..n).map(|f| t.is_traversable(f)).collect();
        for &f in cells {
            grid.set(f, counts);
        }
        t.compute(grid, &PARAMS);
        let class_changed: Vec<u32> = cells.iter().map(|&f| f as u32).collect();
        let traversable_changed: Vec<u32> =
            (0..n).filter(|&f| t.is_traversable(f) != was[f]).map(|f| f as u32).collect();
        c.update(grid, t, &class_changed, &traversable_changed);
    }

    /// A free `side × side` block in a 40 × 40 grid, its candidates computed, and the grid's
    /// unknown cells.
    fn block(side: usize) -> (ReflectionGrid, TraversabilityMap, FrontierCandidates, Vec<usize>) {
        let grid = grid_with(40, 40, (5..5 + side, 5..5 + side));
        let mut t = TraversabilityMap::default();
        t.compute(&grid, &PARAMS);
        let mut c = FrontierCandidates::default();
        c.compute(&grid, &t);
        assert_eq!(c.len(), 4 * (side - 1), "the block's border");
        let unknown = (0..40 * 40).filter(|&f| grid.get(f).is_unknown()).collect();
        (grid, t, c, unknown)
    }

    /// Cells that stop being candidates stay listed until the list holds more than 64 cells and
    /// more than twice the candidates; then the list is compacted to the candidates.
    #[test]
    fn the_list_is_compacted_once_most_of_it_is_stale() {
        // 116 listed, none a candidate once no unknown cell is left: compacted.
        let (mut grid, mut t, mut c, unknown) = block(30);
        set_and_update(&mut grid, &mut t, &mut c, &unknown, FREE);
        assert_matches(&c, &grid, 40, 40);
        assert!(c.is_empty());
        assert_eq!(c.cells.len(), 0, "116 stale cells listed, none a candidate: compacted");

        // 64 listed, none a candidate: not more than 64, so they stay.
        let (mut grid, mut t, mut c, unknown) = block(17);
        set_and_update(&mut grid, &mut t, &mut c, &unknown, FREE);
        assert!(c.is_empty());
        assert_eq!(c.cells.len(), 64, "not more than the 64 cells that make compaction worth it");

        // 116 listed, 58 still candidates: not more than twice them, so they stay. The bottom
        // row and the left column of the block's border turn obstacle (no new unknown neighbour).
        let (mut grid, mut t, mut c, _) = block(30);
        let edge: Vec<usize> = (5..35).map(|x| 5 * 40 + x).chain((6..34).map(|y| y * 40 + 5)).collect();
        set_and_update(&mut grid, &mut t, &mut c, &edge, CellCounts { hits: 2, misses: 0 });
        assert_matches(&c, &grid, 40, 40);
        assert_eq!((c.len(), c.cells.len()), (58, 116), "exactly twice the candidates: kept");
    }
}
