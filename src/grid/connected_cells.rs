//! [`ConnectedCells`]: the cells a robot can reach from its cell, without path costs. They are
//! exactly the cells a whole [`super::ReachabilityMap`] search settles (Holz et al. 2010, Fig. 3,
//! step 2), found by a flood fill that is several times cheaper than the search: so the frontier
//! set stays exact when the search stops at the closest frontiers (issue 16).
//!
//! The search moves 8-connected, but a diagonal step needs both axis cells it cuts past to be
//! passable, and then those cells are reachable too and the diagonal cell is their axis
//! neighbour: diagonal steps add no cell. The reached set is therefore the start cell and the
//! 4-connected passable cells around it.

/// The start cell and every passable cell 4-connected to it (through passable cells), over a
/// `width × height` grid (flat index `y · width + x`). Reusable: a new
/// [`ConnectedCells::compute`] clears only what the last one found.
#[derive(Debug, Clone, Default)]
pub struct ConnectedCells {
    /// One bit per cell of the last grid: found.
    found: Vec<u64>,
    /// The found cells, in the order found (start first).
    cells: Vec<u32>,
}

impl ConnectedCells {
    /// Fills from `start`. The start cell is always found, even if it is not passable itself; if
    /// `passable.len() != width · height` or `start` is outside the grid, nothing is.
    pub fn compute(&mut self, width: usize, height: usize, passable: &[bool], start: usize) {
        for &flat in &self.cells {
            if let Some(word) = self.found.get_mut(flat as usize >> 6) {
                *word = 0;
            }
        }
        self.cells.clear();
        let n = width.checked_mul(height).filter(|&n| u32::try_from(n).is_ok()).unwrap_or(0);
        if passable.len() != n || start >= n {
            return;
        }
        if self.found.len() != n.div_ceil(64) {
            self.found.clear();
            self.found.resize(n.div_ceil(64), 0);
        }
        let Self { found, cells } = self;
        let (w, h) = (width as u32, height as u32);
        found[start >> 6] |= 1 << (start & 63);
        cells.push(start as u32);
        let mut take = |flat: u32, cells: &mut Vec<u32>| {
            let (word, bit) = (&mut found[flat as usize >> 6], 1u64 << (flat & 63));
            if *word & bit == 0 && passable[flat as usize] {
                *word |= bit;
                cells.push(flat);
            }
        };
        // `cells` doubles as the queue: everything before `next` has had its neighbours taken.
        let mut next = 0;
        while let Some(&flat) = cells.get(next) {
            next += 1;
            let (x, y) = (flat % w, flat / w);
            if x + 1 < w {
                take(flat + 1, cells);
            }
            if y + 1 < h {
                take(flat + w, cells);
            }
            if x > 0 {
                take(flat - 1, cells);
            }
            if y > 0 {
                take(flat - w, cells);
            }
        }
    }

    /// The cells found by the last [`Self::compute`], start first.
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// Whether the last [`Self::compute`] found `flat`.
    pub fn contains(&self, flat: usize) -> bool {
        self.found.get(flat >> 6).is_some_and(|word| word >> (flat & 63) & 1 == 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::ReachabilityMap;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_connected_cells_are_what_the_whole_search_reaches() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xf111);
        let (mut connected, mut search) = (ConnectedCells::default(), ReachabilityMap::default());
        for round in 0..120 {
            let (w, h) = (rng.random_range(1..50), rng.random_range(1..50));
            let density = [0.0, 0.2, 0.4, 0.55][round % 4];
            let passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
            let start = rng.random_range(0..w * h);
            connected.compute(w, h, &passable, start);
            search.compute(w, h, &passable, start);
            let mut a = connected.cells().to_vec();
            let mut b = search.reached().to_vec();
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b, "round {round}");
            assert!((0..w * h).all(|f| connected.contains(f) == search.is_reachable(f)), "round {round}");
            assert_eq!(connected.cells()[0] as usize, start);
        }
    }

    #[test]
    fn invalid_input_finds_nothing_and_a_blocked_start_is_found() {
        let mut connected = ConnectedCells::default();
        connected.compute(3, 3, &[true; 8], 0);
        assert!(connected.cells().is_empty() && !connected.contains(0));
        connected.compute(3, 3, &[true; 9], 9);
        assert!(connected.cells().is_empty());
        // A blocked start in the middle of a passable ring: found, and the ring with it; a
        // diagonal-only neighbour is not (its sides are blocked).
        let passable = [false, true, false, true, false, true, false, false, false];
        connected.compute(3, 3, &passable, 4);
        let mut cells = connected.cells().to_vec();
        cells.sort_unstable();
        assert_eq!(cells, vec![1, 3, 4, 5]);
        assert!(!connected.contains(8));
    }
}
