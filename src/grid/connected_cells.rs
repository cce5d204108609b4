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
//! any path that crossed a blob can go around it, so every remaining cell is still reached.
//!
//! Where a check fails the set may have split, and what is cut off is nearly always small (the
//! tip of a strip of free cells along a frontier, a room behind a door that closed). Searches
//! over the found cells start at once from the start cell and from every found cell around the
//! failed blobs, one cell each in turn, and two that meet become one. Every piece the closed
//! cells can have cut off holds a cell around a failed blob (a path from the start that crosses
//! only bypassed blobs can be rerouted around them), so when all searches but one have run out,
//! those are exactly the cut-off pieces (dropped), unless the start's is among them; then, or
//! once the searches have visited [`SPLIT_SEARCH_MAX_FRACTION`] of the set (at least
//! [`SPLIT_SEARCH_MIN_CELLS`]), it fills again
//! from the start. The cost is that of the smaller side, not of the whole set.

use super::CellSet;
use rustc_hash::FxHashMap;

/// How far beyond a closed blob's bounding box the local connectivity check may go.
pub const WINDOW_MARGIN_CELLS: usize = 4;

/// The searches that tell a split from a detour stop, and the set is filled again, once they
/// have visited this fraction of the found cells: a hashed visit costs several times a fill's.
pub const SPLIT_SEARCH_MAX_FRACTION: f64 = 0.125;
/// ... or this many cells, if more (a small set is cheap to search either way).
pub const SPLIT_SEARCH_MIN_CELLS: usize = 4096;

/// The start cell and every passable cell 4-connected to it (through passable cells), over a
/// `width × height` grid (flat index `y · width + x`).
#[derive(Debug, Clone, Default)]
pub struct ConnectedCells {
    /// One bit per cell of the last grid: found.
    found: Vec<u64>,
    /// How many bits of `found` are set.
    found_count: usize,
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
    /// Grown and trimmed where passability changed, dropping the pieces the closed cells cut off.
    Split,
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
        self.found_count = 1;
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
        let trimmed = if follows { self.trim(passable, changed, start as u32) } else { Trim::Failed };
        if trimmed == Trim::Failed || !self.contains(start) {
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
                self.found_count += 1;
                self.queue.push(c);
            }
        }
        self.grow(passable);
        if trimmed == Trim::Split { ConnectedUpdate::Split } else { ConnectedUpdate::Followed }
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
        let Self { found, found_count, queue, .. } = self;
        let mut take = |flat: u32, queue: &mut Vec<u32>| {
            if !bit(found, flat) && passable.includes(flat as usize) {
                set(found, flat);
                *found_count += 1;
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
    /// piece, or drops the pieces that are not (module docs).
    fn trim<P: CellSet + ?Sized>(&mut self, passable: &P, changed: &[u32], start: u32) -> Trim {
        let closed: Vec<u32> = changed
            .iter()
            .copied()
            .filter(|&c| bit(&self.found, c) && !passable.includes(c as usize))
            .collect();
        if closed.is_empty() {
            return Trim::Whole;
        }
        for &c in &closed {
            clear(&mut self.found, c);
        }
        self.found_count -= closed.len();
        if !bit(&self.found, start) {
            return Trim::Failed;
        }
        // `marks` holds the closed cells not yet put in a blob.
        for &c in &closed {
            set(&mut self.marks, c);
        }
        // The found cells around the blobs whose check failed.
        let mut sides = Vec::new();
        for &seed in &closed {
            if !bit(&self.marks, seed) {
                continue;
            }
            let blob = self.take_blob(seed);
            self.check_bypass(passable, &blob, &mut sides);
        }
        if sides.is_empty() {
            return Trim::Whole;
        }
        if self.drop_cut_off(start, &sides) { Trim::Split } else { Trim::Failed }
    }

    /// Searches from `start` and from each of `sides` in turn until at most one search is still
    /// going, and clears the cells of the searches that ran out: the pieces cut off from the start
    /// (module docs). `false` if the start's own search ran out or the searches grew too large,
    /// and nothing is cleared then.
    fn drop_cut_off(&mut self, start: u32, sides: &[u32]) -> bool {
        let (w, h) = (self.width as u32, self.height as u32);
        let budget =
            ((self.found_count as f64 * SPLIT_SEARCH_MAX_FRACTION) as usize).max(SPLIT_SEARCH_MIN_CELLS);
        // Search `i` labels the cells it visits with `i`; `group[i]` is the search it merged into
        // (a union-find over the searches), `open` the cells it has still to expand.
        let mut label: FxHashMap<u32, u32> = FxHashMap::default();
        let mut group: Vec<u32> = Vec::new();
        let mut open: Vec<Vec<u32>> = Vec::new();
        for &seed in std::iter::once(&start).chain(sides) {
            if label.contains_key(&seed) {
                continue;
            }
            label.insert(seed, group.len() as u32);
            group.push(group.len() as u32);
            open.push(vec![seed]);
        }
        fn root(group: &mut [u32], mut i: u32) -> u32 {
            while group[i as usize] != i {
                let up = group[group[i as usize] as usize];
                group[i as usize] = up;
                i = up;
            }
            i
        }
        // The searches still going, as roots of `group`; the ones that ran out.
        let mut going: Vec<u32> = (0..group.len() as u32).collect();
        let mut ran_out: Vec<u32> = Vec::new();
        while going.len() > 1 {
            if label.len() > budget {
                return false;
            }
            let mut i = 0;
            while i < going.len() {
                let me = going[i];
                let Some(cell) = open[me as usize].pop() else {
                    ran_out.push(me);
                    going.remove(i);
                    continue;
                };
                for n in neighbours_4(cell, w, h) {
                    if !bit(&self.found, n) {
                        continue;
                    }
                    match label.get(&n) {
                        None => {
                            label.insert(n, me);
                            open[me as usize].push(n);
                        }
                        Some(&l) => {
                            let other = root(&mut group, l);
                            if other != me {
                                // Merge the other search into this one.
                                group[other as usize] = me;
                                let taken = std::mem::take(&mut open[other as usize]);
                                open[me as usize].extend(taken);
                                going.retain(|&g| g != other);
                            }
                        }
                    }
                }
                // `going` may have lost an entry before `me`: find `me` again.
                i = going.iter().position(|&g| g == me).map_or(i, |p| p + 1);
            }
        }
        let start_root = root(&mut group, 0);
        if ran_out.contains(&start_root) {
            return false;
        }
        let mut dropped = 0;
        for (&cell, &l) in &label {
            if root(&mut group, l) != start_root {
                clear(&mut self.found, cell);
                dropped += 1;
            }
        }
        self.found_count -= dropped;
        true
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
    /// window; if not, they are added to `sides`.
    fn check_bypass<P: CellSet + ?Sized>(&mut self, passable: &P, blob: &[u32], sides: &mut Vec<u32>) {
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
        let Some(&first) = around.first() else { return };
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
        if !bypassed {
            sides.extend(around);
        }
    }
}

/// What [`ConnectedCells::trim`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trim {
    /// The rest of the set is one piece.
    Whole,
    /// Pieces cut off from the start were dropped.
    Split,
    /// Undecided: fill again.
    Failed,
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
mod tests;
