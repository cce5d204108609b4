//! [`ConnectedCells`]: the cells a robot can reach from its cell, without path costs. They are
//! exactly the cells a whole [`super::ReachabilityMap`] search settles (Holz et al. 2010, Fig. 3,
//! step 2), found by a flood fill that is several times cheaper than the search, and kept up to
//! date where passability changed: so the frontier set stays exact when the search stops at the
//! closest frontiers (issue 16).
//!
//! The search moves 8-connected, but a diagonal step needs both axis cells it cuts past to be
//! passable, and then those cells are reachable too and the diagonal cell is their axis
//! neighbour: diagonal steps add no cell. The reached set is therefore the start cell and the
//! 4-connected passable cells around it.
//!
//! # Updates
//!
//! Between two plans a few cells change: free space opens up, and cells near a newly mapped
//! obstacle close. [`ConnectedCells::update`] grows the set from the opened cells that touch it.
//! For the closed ones it drops them and checks locally that the set is still one piece: the
//! closed cells form blobs (4-connected among themselves), and if the found cells around each
//! blob are connected to each other within a window of [`WINDOW_MARGIN_CELLS`] around the blob,
//! any path that crossed a blob can go around it, so every remaining cell is still reached. If
//! a check fails (the set may have split), it fills again from the start.

use super::CellSet;

/// How far beyond a closed blob's bounding box the local connectivity check may go.
pub const WINDOW_MARGIN_CELLS: usize = 4;

/// The start cell and every passable cell 4-connected to it (through passable cells), over a
/// `width × height` grid (flat index `y · width + x`).
#[derive(Debug, Clone, Default)]
pub struct ConnectedCells {
    /// One bit per cell of the last grid: found.
    found: Vec<u64>,
    width: usize,
    height: usize,
    /// Whether the start cell of the last fill was passable: then the found cells are one
    /// 4-connected component of passable cells, which [`Self::update`] can follow.
    pure_component: bool,
    /// Scratch: the fill's queue.
    queue: Vec<u32>,
    /// Scratch: cells marked by the local check (a bitset, cleared after each check).
    marks: Vec<u64>,
    marked: Vec<u32>,
}

/// How [`ConnectedCells::update`] brought the set up to date.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectedUpdate {
    /// Filled again from the start.
    Filled,
    /// Grown and trimmed where passability changed.
    Followed,
}

impl ConnectedCells {
    /// Fills from `start`. The start cell is always found, even if it is not passable itself; if
    /// `passable` is not over `width · height` cells or `start` is outside the grid, nothing is.
    pub fn compute<P: CellSet + ?Sized>(&mut self, width: usize, height: usize, passable: &P, start: usize) {
        self.pure_component = false;
        let n = width.checked_mul(height).filter(|&n| u32::try_from(n).is_ok()).unwrap_or(0);
        self.found.clear();
        self.found.resize(n.div_ceil(64), 0);
        if passable.cell_count() != n || start >= n {
            return;
        }
        self.marks.clear();
        self.marks.resize(n.div_ceil(64), 0);
        self.width = width;
        self.height = height;
        self.pure_component = passable.includes(start);
        set(&mut self.found, start as u32);
        self.queue.clear();
        self.queue.push(start as u32);
        self.grow(passable);
    }

    /// [`Self::compute`] for the same grid after the cells in `changed` (and no others) changed
    /// their passability since the last compute or update (see the module docs). Gives the same
    /// set as [`Self::compute`]; a start that is not passable, or not found, is a compute.
    pub fn update<P: CellSet + ?Sized>(
        &mut self,
        width: usize,
        height: usize,
        passable: &P,
        start: usize,
        changed: &[u32],
    ) -> ConnectedUpdate {
        let n = width * height;
        let follows = self.pure_component
            && self.width == width
            && self.height == height
            && passable.cell_count() == n
            && start < n
            && passable.includes(start);
        if !follows || !self.trim(passable, changed) || !self.contains(start) {
            self.compute(width, height, passable, start);
            return ConnectedUpdate::Filled;
        }
        let (w, h) = (width as u32, height as u32);
        self.queue.clear();
        for &c in changed {
            if !passable.includes(c as usize) || bit(&self.found, c) {
                continue;
            }
            if neighbours_4(c, w, h).any(|n| bit(&self.found, n)) {
                set(&mut self.found, c);
                self.queue.push(c);
            }
        }
        self.grow(passable);
        ConnectedUpdate::Followed
    }

    /// Whether the last [`Self::compute`] or [`Self::update`] found `flat`.
    pub fn contains(&self, flat: usize) -> bool {
        self.found.get(flat >> 6).is_some_and(|word| word >> (flat & 63) & 1 == 1)
    }

    /// The found cells, ascending.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        super::set_bits(&self.found)
    }

    /// Takes every passable cell 4-connected to the queued cells that is not found yet.
    fn grow<P: CellSet + ?Sized>(&mut self, passable: &P) {
        let (w, h) = (self.width as u32, self.height as u32);
        let Self { found, queue, .. } = self;
        let mut take = |flat: u32, queue: &mut Vec<u32>| {
            if !bit(found, flat) && passable.includes(flat as usize) {
                set(found, flat);
                queue.push(flat);
            }
        };
        while let Some(flat) = queue.pop() {
            let (x, y) = (flat % w, flat / w);
            if x + 1 < w {
                take(flat + 1, queue);
            }
            if y + 1 < h {
                take(flat + w, queue);
            }
            if x > 0 {
                take(flat - 1, queue);
            }
            if y > 0 {
                take(flat - w, queue);
            }
        }
    }

    /// Drops the found cells that closed and checks, blob by blob, that the rest is still one
    /// piece (module docs); `false` if a check fails.
    fn trim<P: CellSet + ?Sized>(&mut self, passable: &P, changed: &[u32]) -> bool {
        let closed: Vec<u32> = changed
            .iter()
            .copied()
            .filter(|&c| bit(&self.found, c) && !passable.includes(c as usize))
            .collect();
        if closed.is_empty() {
            return true;
        }
        for &c in &closed {
            clear(&mut self.found, c);
        }
        // `marks` holds the closed cells not yet put in a blob.
        for &c in &closed {
            set(&mut self.marks, c);
        }
        let mut ok = true;
        for &seed in &closed {
            if !bit(&self.marks, seed) {
                continue;
            }
            let blob = self.take_blob(seed);
            if ok && !self.blob_is_bypassed(passable, &blob) {
                ok = false;
            }
        }
        ok
    }

    /// The blob of closed cells (marked in `marks`) 4-connected to `seed`, unmarked.
    fn take_blob(&mut self, seed: u32) -> Vec<u32> {
        let (w, h) = (self.width as u32, self.height as u32);
        clear(&mut self.marks, seed);
        let mut blob = vec![seed];
        let mut next = 0;
        while let Some(&c) = blob.get(next) {
            next += 1;
            for n in neighbours_4(c, w, h) {
                if bit(&self.marks, n) {
                    clear(&mut self.marks, n);
                    blob.push(n);
                }
            }
        }
        blob
    }

    /// Whether the found cells around `blob` are connected to each other within the blob's
    /// window.
    fn blob_is_bypassed<P: CellSet + ?Sized>(&mut self, passable: &P, blob: &[u32]) -> bool {
        let (w, h) = (self.width as u32, self.height as u32);
        let m = WINDOW_MARGIN_CELLS as u32;
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
        for &c in blob {
            let (x, y) = (c % w, c / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        let (x0, y0) = (x0.saturating_sub(m), y0.saturating_sub(m));
        let (x1, y1) = ((x1 + m).min(w - 1), (y1 + m).min(h - 1));
        let inside = |c: u32| {
            let (x, y) = (c % w, c / w);
            x >= x0 && x <= x1 && y >= y0 && y <= y1
        };
        // The found cells next to the blob.
        let mut around: Vec<u32> = Vec::new();
        for &c in blob {
            for n in neighbours_4(c, w, h) {
                if bit(&self.found, n) {
                    around.push(n);
                }
            }
        }
        let Some(&first) = around.first() else { return false };
        // Fill from one of them over found cells inside the window; all must be reached.
        let Self { found, marks, marked, .. } = self;
        marked.clear();
        set(marks, first);
        marked.push(first);
        let mut next = 0;
        while let Some(&c) = marked.get(next) {
            next += 1;
            for n in neighbours_4(c, w, h) {
                if inside(n) && !bit(marks, n) && bit(found, n) && passable.includes(n as usize) {
                    set(marks, n);
                    marked.push(n);
                }
            }
        }
        let bypassed = around.iter().all(|&c| bit(marks, c));
        for &c in marked.iter() {
            clear(marks, c);
        }
        bypassed
    }
}

/// The 4-neighbours of `c` inside a `w × h` grid.
#[inline(always)]
fn neighbours_4(c: u32, w: u32, h: u32) -> impl Iterator<Item = u32> {
    let (x, y) = (c % w, c / w);
    [(x + 1 < w, c + 1), (y + 1 < h, c + w), (x > 0, c.wrapping_sub(1)), (y > 0, c.wrapping_sub(w))]
        .into_iter()
        .filter_map(|(inside, n)| inside.then_some(n))
}

#[inline(always)]
fn bit(bits: &[u64], flat: u32) -> bool {
    bits[flat as usize >> 6] >> (flat & 63) & 1 == 1
}

#[inline(always)]
fn set(bits: &mut [u64], flat: u32) {
    bits[flat as usize >> 6] |= 1 << (flat & 63);
}

#[inline(always)]
fn clear(bits: &mut [u64], flat: u32) {
    bits[flat as usize >> 6] &= !(1 << (flat & 63));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::ReachabilityMap;
    use rand::{Rng, SeedableRng};

    fn sorted_reached(search: &ReachabilityMap) -> Vec<u32> {
        let mut b = search.reached().to_vec();
        b.sort_unstable();
        b
    }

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
            assert_eq!(connected.iter().collect::<Vec<_>>(), sorted_reached(&search), "round {round}");
            assert!((0..w * h).all(|f| connected.contains(f) == search.is_reachable(f)), "round {round}");
            assert!(connected.contains(start));
        }
    }

    #[test]
    fn invalid_input_finds_nothing_and_a_blocked_start_is_found() {
        let mut connected = ConnectedCells::default();
        connected.compute(3, 3, &[true; 8], 0);
        assert!(connected.iter().next().is_none() && !connected.contains(0));
        connected.compute(3, 3, &[true; 9], 9);
        assert!(connected.iter().next().is_none());
        // A blocked start in the middle of a passable ring: found, and the ring with it; a
        // diagonal-only neighbour is not (its sides are blocked).
        let passable = [false, true, false, true, false, true, false, false, false];
        connected.compute(3, 3, &passable, 4);
        assert_eq!(connected.iter().collect::<Vec<_>>(), vec![1, 3, 4, 5]);
        assert!(!connected.contains(8));
    }

    /// Passability changed at random between updates, cells opening and closing (discs of
    /// closed cells, as a newly mapped obstacle makes): every update finds what a compute finds,
    /// and many follow the changes instead of filling again.
    #[test]
    fn updates_find_what_a_compute_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xf112);
        let (mut incremental, mut search) = (ConnectedCells::default(), ReachabilityMap::default());
        let (mut followed, mut updates) = (0, 0);
        for density in [0.25, 0.4, 0.5] {
            let (w, h) = (48, 36);
            let mut passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
            let start = 18 * w + 24;
            passable[start] = true;
            incremental.compute(w, h, &passable, start);
            for round in 0..150 {
                let mut changed = Vec::new();
                let (cx, cy) = (rng.random_range(0..w) as i64, rng.random_range(0..h) as i64);
                let closing = rng.random_bool(0.4);
                let r = rng.random_range(0..3i64);
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (x, y) = (cx + dx, cy + dy);
                        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 || dx * dx + dy * dy > r * r {
                            continue;
                        }
                        let c = y as usize * w + x as usize;
                        if c != start && passable[c] == closing {
                            passable[c] = !closing;
                            changed.push(c as u32);
                        }
                    }
                }
                updates += 1;
                followed += usize::from(
                    incremental.update(w, h, &passable, start, &changed) == ConnectedUpdate::Followed,
                );
                search.compute(w, h, &passable, start);
                assert_eq!(
                    incremental.iter().collect::<Vec<_>>(),
                    sorted_reached(&search),
                    "{density} round {round}"
                );
            }
        }
        assert!(followed > updates / 3 && followed < updates, "{followed} of {updates} updates followed");
        // A start outside the set is a fill.
        let passable = vec![true; 100];
        incremental.compute(10, 10, &passable, 0);
        let mut cut = passable.clone();
        for y in 0..10 {
            cut[y * 10 + 5] = false;
        }
        let changed: Vec<u32> = (0..10).map(|y| y * 10 + 5).collect();
        assert_eq!(
            incremental.update(10, 10, &cut, 0, &changed),
            ConnectedUpdate::Filled,
            "a wall splits it"
        );
        assert_eq!(incremental.iter().count(), 50);
        assert_eq!(incremental.update(10, 10, &cut, 9, &[]), ConnectedUpdate::Filled, "start not found");
        assert_eq!(incremental.iter().count(), 40);
    }
}
