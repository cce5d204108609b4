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
