//! The reachability map of Holz et al. 2010, sec. 2.2 (Fig. 3, step 2): a path search from the
//! robot's cell without a goal ("the internally used A* planner turns into Dijkstra's
//! algorithm"), storing for every reached cell the length of the shortest path and the preceding
//! cell on it.
//!
//! # Exact Dijkstra with a three-bucket queue
//!
//! Moves are 8-connected with Euclidean step costs: 1 for axis steps and √2 for diagonal steps (in
//! cells). Entries are kept in buckets of width 1 (the smallest edge cost): bucket `b` holds the
//! tentative costs in `[b, b + 1)`. When bucket `b` is the lowest non-empty one, every entry in it
//! is final: a relaxation from any cell of cost `c ≥ b` yields at least `c + 1 ≥ b + 1`, outside
//! bucket `b`, so no entry of bucket `b` can still improve another one, whatever their order
//! inside the bucket. Relaxations from bucket `b` land in `b + 1` or `b + 2` (since
//! `c + √2 < b + 3`), so a circular array of three buckets suffices.
//!
//! Entries are bare cell indices; the cost lives only in the cost array. A cell whose tentative
//! cost drops within the same bucket needs no new entry (its entry is read with the current cost
//! when popped); one whose cost drops into an earlier bucket is pushed there, and the entry left
//! behind is skipped when popped because the cell's cost no longer lies in that bucket (lazy
//! deletion). So every bucket holds each cell at most once, and this is exact Dijkstra at O(1) per
//! queue operation. Buckets are drained in a fixed (last in, first out) order, neighbours are
//! relaxed in [`NEIGHBOURS_8`] order, and an equal cost never replaces a predecessor, so ties are
//! broken the same way on every run.

use super::{CellSet, ChunkedCells, NEIGHBOURS_8};

/// Predecessor code of the start cell and of unreached cells.
const NO_PREDECESSOR: u8 = u8::MAX;

/// Step costs in cells, by [`NEIGHBOURS_8`] index.
const STEP_COST_CELLS: [f32; 8] = {
    let d = std::f32::consts::SQRT_2;
    [1.0, 1.0, 1.0, 1.0, d, d, d, d]
};

// The unrolled relaxation in `ReachabilityMap::compute` hard-codes this direction order.
const _: () = {
    let expected = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];
    let mut i = 0;
    while i < 8 {
        assert!(NEIGHBOURS_8[i].0 == expected[i].0 && NEIGHBOURS_8[i].1 == expected[i].1);
        i += 1;
    }
};

/// Shortest path costs and predecessors from a start cell over the passable cells of a grid.
/// Reusable: a new [`ReachabilityMap::compute`] on a grid of the same size resets only the cells
/// the previous call reached.
#[derive(Debug, Clone)]
pub struct ReachabilityMap {
    width: usize,
    height: usize,
    start: usize,
    /// Path cost in cells by flat index; `f32::INFINITY` if unreached. Chunked: a search reaches
    /// the known free space, a fraction of the grid (5 bytes per grid cell with the predecessors
    /// otherwise: 24.6 MB on `ipa_office_g`).
    cost_cells: ChunkedCells<f32>,
    /// The step that led into each cell, as an index into [`NEIGHBOURS_8`] (the predecessor is
    /// `cell − NEIGHBOURS_8[code]`), or `NO_PREDECESSOR`.
    predecessor: ChunkedCells<u8>,
    /// Settled cells in settling order.
    reached: Vec<u32>,
    /// Every cell with a path cost below this is settled (`f32::INFINITY`: the search ran to the
    /// end); see [`ReachabilityMap::compute_until`].
    settled_below_cells: f32,
    /// Cells by `floor(cost) mod 3` (see the module docs).
    buckets: [Vec<u32>; 3],
}

impl Default for ReachabilityMap {
    fn default() -> Self {
        Self {
            width: 0,
            height: 0,
            start: 0,
            cost_cells: ChunkedCells::new(0, f32::INFINITY),
            predecessor: ChunkedCells::new(0, NO_PREDECESSOR),
            reached: Vec::new(),
            settled_below_cells: 0.0,
            buckets: Default::default(),
        }
    }
}

impl ReachabilityMap {
    /// Runs the goal-less search on a `width × height` grid (flat index `y · width + x`) from
    /// `start`. The start cell is always settled with cost 0, even if it is not passable itself;
    /// other cells are entered only if `passable`. A diagonal step is allowed only if both axis
    /// cells it cuts past are passable (no corner cutting). If `passable` is not over `width · height` cells
    /// or `start` is outside the grid, nothing is reachable.
    pub fn compute<P: CellSet + ?Sized>(&mut self, width: usize, height: usize, passable: &P, start: usize) {
        self.compute_until(width, height, passable, start, |_| false, usize::MAX);
    }

    /// [`Self::compute`], stopped once `targets` cells with `is_target` are settled and every
    /// cell as close as the last of them: what a strategy that wants only the closest targets
    /// needs (issue 16: a search that stops when the answer is known). Every settled cell has
    /// the cost and predecessor the whole search gives it, since the search settles cells in the
    /// same order up to the stop; the cells not settled read as unreached. With fewer targets
    /// than asked for, the search runs to the end; with `targets == 0` it settles nothing.
    /// [`Self::settled_below_cells`] says how far it went.
    pub fn compute_until<P: CellSet + ?Sized>(
        &mut self,
        width: usize,
        height: usize,
        passable: &P,
        start: usize,
        mut is_target: impl FnMut(u32) -> bool,
        targets: usize,
    ) {
        self.reset(width, height);
        self.start = start;
        let n = self.cost_cells.len();
        if passable.cell_count() != n || start >= n {
            return;
        }
        let Self { cost_cells, predecessor, reached, buckets, .. } = self;
        // u32 arithmetic: the grid has fewer than 2^32 cells (checked in `reset`).
        let (w, h) = (width as u32, height as u32);

        cost_cells[start] = 0.0;
        buckets[0].push(start as u32);
        let mut bucket: u32 = 0;
        let mut empty_in_a_row = 0;
        let mut targets_settled = 0;
        while empty_in_a_row < 3 {
            if targets_settled >= targets {
                // Bucket `bucket − 1` held the last target asked for and is finished: every cell
                // of cost below `bucket` is settled. The entries left are in the next two buckets;
                // those whose cell has a tentative cost (not stale entries of settled cells) are
                // made unreached again.
                for entry in buckets.iter_mut().flat_map(|b| b.drain(..)) {
                    let cell = entry as usize;
                    if cost_cells[cell] >= bucket as f32 {
                        cost_cells[cell] = f32::INFINITY;
                        predecessor[cell] = NO_PREDECESSOR;
                    }
                }
                self.settled_below_cells = bucket as f32;
                return;
            }
            let slot = (bucket % 3) as usize;
            if buckets[slot].is_empty() {
                empty_in_a_row += 1;
                bucket += 1;
                continue;
            }
            empty_in_a_row = 0;
            // Relaxations never target this slot (see the module docs), so pop until it is empty.
            while let Some(flat) = buckets[slot].pop() {
                let cost = cost_cells[flat as usize];
                if cost as u32 != bucket {
                    continue; // stale: the cell moved to an earlier bucket and was settled there
                }
                reached.push(flat);
                if targets_settled < targets && is_target(flat) {
                    targets_settled += 1;
                }
                let (x, y) = (flat % w, flat / w);
                // Wrapping: a neighbour index is only used once its bounds test has passed.
                let (east, north) = (flat.wrapping_add(1), flat.wrapping_add(w));
                let (west, south) = (flat.wrapping_sub(1), flat.wrapping_sub(w));
                // Axis neighbours that exist and are passable; a diagonal needs both its sides.
                let e = x + 1 < w && passable.includes(east as usize);
                let nn = y + 1 < h && passable.includes(north as usize);
                let ww = x > 0 && passable.includes(west as usize);
                let ss = y > 0 && passable.includes(south as usize);
                let mut step = |next: u32, dir: u8| {
                    relax(cost_cells, predecessor, buckets, bucket, cost, next, dir);
                };
                if e {
                    step(east, 0);
                }
                if nn {
                    step(north, 1);
                }
                if ww {
                    step(west, 2);
                }
                if ss {
                    step(south, 3);
                }
                if e && nn && passable.includes((north + 1) as usize) {
                    step(north + 1, 4);
                }
                if ww && nn && passable.includes((north - 1) as usize) {
                    step(north - 1, 5);
                }
                if ww && ss && passable.includes((south - 1) as usize) {
                    step(south - 1, 6);
                }
                if e && ss && passable.includes((south + 1) as usize) {
                    step(south + 1, 7);
                }
            }
            bucket += 1;
        }
    }

    /// How far the last search went: every cell with a path cost below this many cells is
    /// settled; `f32::INFINITY` if the search ran to the end (see [`Self::compute_until`]).
    pub fn settled_below_cells(&self) -> f32 {
        self.settled_below_cells
    }

    /// Shortest path cost from the start to `flat` in cells (`f32::INFINITY` if unreachable or
    /// outside the grid, or not settled by a [`Self::compute_until`]).
    pub fn cost_cells(&self, flat: usize) -> f32 {
        self.cost_cells.get(flat).unwrap_or(f32::INFINITY)
    }

    /// Whether `flat` was reached (the start cell always is, for valid input).
    pub fn is_reachable(&self, flat: usize) -> bool {
        self.cost_cells(flat).is_finite()
    }

    /// The start cell of the last [`ReachabilityMap::compute`].
    pub fn start(&self) -> usize {
        self.start
    }

    /// The reached cells in the order they were settled (start first). Costs along this order are
    /// non-decreasing up to less than one cell.
    pub fn reached(&self) -> &[u32] {
        &self.reached
    }

    /// The cell before `flat` on its shortest path (`None` for the start cell and unreached cells).
    pub fn predecessor(&self, flat: usize) -> Option<usize> {
        let code = self.predecessor.get(flat)?;
        let &(dx, dy) = NEIGHBOURS_8.get(code as usize)?;
        let prev = flat as isize - (dy as isize * self.width as isize + dx as isize);
        usize::try_from(prev).ok()
    }

    /// The shortest path `start ..= goal`, read back from the predecessors; `None` if `goal` is
    /// unreachable.
    pub fn path_to(&self, goal: usize) -> Option<Vec<usize>> {
        if !self.is_reachable(goal) {
            return None;
        }
        let mut path = vec![goal];
        let mut cell = goal;
        while cell != self.start {
            cell = self.predecessor(cell)?;
            path.push(cell);
            if path.len() > self.reached.len() {
                return None; // unreachable by construction: predecessors form a tree
            }
        }
        path.reverse();
        Some(path)
    }

    /// Makes every cell unreached for a grid of `width × height`, touching only the cells reached
    /// last time when the size is unchanged.
    fn reset(&mut self, width: usize, height: usize) {
        let n = width.checked_mul(height).filter(|&n| u32::try_from(n).is_ok()).unwrap_or(0);
        if width == self.width && height == self.height && self.cost_cells.len() == n {
            for &flat in &self.reached {
                self.cost_cells[flat as usize] = f32::INFINITY;
                self.predecessor[flat as usize] = NO_PREDECESSOR;
            }
        } else {
            self.width = width;
            self.height = height;
            self.cost_cells = ChunkedCells::new(n, f32::INFINITY);
            self.predecessor = ChunkedCells::new(n, NO_PREDECESSOR);
        }
        self.reached.clear();
        self.settled_below_cells = f32::INFINITY;
        for bucket in &mut self.buckets {
            bucket.clear();
        }
    }
}

/// Relaxes the step `dir` into cell `next` from a settled cell of cost `cost` in bucket `bucket`.
#[inline(always)]
fn relax(
    cost_cells: &mut ChunkedCells<f32>,
    predecessor: &mut ChunkedCells<u8>,
    buckets: &mut [Vec<u32>; 3],
    bucket: u32,
    cost: f32,
    next: u32,
    dir: u8,
) {
    let next_cost = cost + STEP_COST_CELLS[dir as usize];
    // A cell only looked at allocates no chunk.
    if let Some(old) = cost_cells.lower_to(next as usize, next_cost) {
        // `as u32` floors; infinity saturates to `u32::MAX`, which is never a live bucket.
        let (target, previous) = (next_cost as u32, old as u32);
        predecessor[next as usize] = dir;
        debug_assert!(target == bucket + 1 || target == bucket + 2, "see the module docs");
        if target != previous {
            buckets[(target % 3) as usize].push(next);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    use std::f32::consts::SQRT_2;

    /// `'.'` passable, `'#'` blocked, first line is the top row.
    fn passable_from_picture(rows: &[&str]) -> (usize, usize, Vec<bool>) {
        let (width, height) = (rows[0].len(), rows.len());
        let mut passable = vec![false; width * height];
        for (row, line) in rows.iter().enumerate() {
            for (x, c) in line.bytes().enumerate() {
                passable[(height - 1 - row) * width + x] = c == b'.';
            }
        }
        (width, height, passable)
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    /// Plain Dijkstra with a binary heap, in f64, with the same moves.
    fn reference_costs(width: usize, height: usize, passable: &[bool], start: usize) -> Vec<f64> {
        let mut cost = vec![f64::INFINITY; width * height];
        let mut heap = BinaryHeap::new();
        cost[start] = 0.0;
        heap.push(Reverse(((0.0f64).to_bits(), start)));
        let (wi, hi) = (width as i64, height as i64);
        let inside = |x, y| (0..wi).contains(&x) && (0..hi).contains(&y);
        let open = |x, y| inside(x, y) && passable[(y * wi + x) as usize];
        while let Some(Reverse((bits, flat))) = heap.pop() {
            let c = f64::from_bits(bits);
            if c > cost[flat] {
                continue;
            }
            let (x, y) = ((flat % width) as i64, (flat / width) as i64);
            for &(dx, dy) in &NEIGHBOURS_8 {
                let (nx, ny) = (x + dx as i64, y + dy as i64);
                let diagonal = dx != 0 && dy != 0;
                if !open(nx, ny) || (diagonal && !(open(nx, y) && open(x, ny))) {
                    continue;
                }
                let next = ny as usize * width + nx as usize;
                let nc = c + if diagonal { std::f64::consts::SQRT_2 } else { 1.0 };
                if nc < cost[next] {
                    cost[next] = nc;
                    heap.push(Reverse((nc.to_bits(), next)));
                }
            }
        }
        cost
    }

    fn check_paths(map: &ReachabilityMap, width: usize, passable: &[bool]) {
        for &goal in map.reached() {
            let path = map.path_to(goal as usize).expect("reached cells have a path");
            assert_eq!(path[0], map.start());
            assert_eq!(*path.last().unwrap(), goal as usize);
            let mut cost = 0.0f32;
            for step in path.windows(2) {
                let (ax, ay) = ((step[0] % width) as i64, (step[0] / width) as i64);
                let (bx, by) = ((step[1] % width) as i64, (step[1] / width) as i64);
                let (dx, dy) = (bx - ax, by - ay);
                assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0), "{step:?}");
                assert!(passable[step[1]]);
                let sides = [ay as usize * width + bx as usize, by as usize * width + ax as usize];
                assert!(dx == 0 || dy == 0 || sides.iter().all(|&c| passable[c]), "corner cut");
                cost += if dx != 0 && dy != 0 { SQRT_2 } else { 1.0 };
            }
            assert_eq!(cost, map.cost_cells(goal as usize));
        }
    }

    #[test]
    fn known_costs_in_open_space() {
        let (w, h) = (12, 9);
        let mut map = ReachabilityMap::default();
        map.compute(w, h, &vec![true; w * h], 0);
        assert_eq!(map.cost_cells(0), 0.0);
        assert_eq!(map.cost_cells(7), 7.0, "straight line");
        assert_eq!(map.cost_cells(5 * w), 5.0, "straight line up");
        assert!(close(map.cost_cells(6 * w + 6), 6.0 * SQRT_2), "pure diagonal");
        assert!(close(map.cost_cells(w + 3), 2.0 + SQRT_2), "dx = 3, dy = 1");
        assert_eq!(map.reached().len(), w * h);
        assert_eq!(map.reached()[0], 0);
        assert_eq!(map.predecessor(0), None);
        assert_eq!(map.predecessor(7), Some(6));
        assert_eq!(map.path_to(0), Some(vec![0]));
        assert_eq!(map.path_to(3), Some(vec![0, 1, 2, 3]));
    }

    #[test]
    fn wall_forces_a_detour_without_corner_cutting() {
        #[rustfmt::skip]
        let (w, h, passable) = passable_from_picture(&[
            ".......",
            "...#...",
            "...#...",
            "...#...",
            ".......",
        ]);
        let (start, goal) = (2 * w + 1, 2 * w + 5);
        let mut map = ReachabilityMap::default();
        map.compute(w, h, &passable, start);
        // (1,2) → (2,3) diagonal, then (2,4), (3,4), (4,4) axis (the diagonal past the wall's end
        // would cut its corner), then (5,3) diagonal and (5,2): 4 + 2√2 (not 4√2).
        assert!(close(map.cost_cells(goal), 4.0 + 2.0 * SQRT_2), "{}", map.cost_cells(goal));
        let path = map.path_to(goal).unwrap();
        assert_eq!(path.len(), 7);
        check_paths(&map, w, &passable);
    }

    #[test]
    fn corner_cutting_is_forbidden() {
        // Start (0,0); (1,0) and (0,1) blocked; (1,1) free: the diagonal would squeeze through.
        let mut map = ReachabilityMap::default();
        map.compute(2, 2, &[true, false, false, true], 0);
        assert!(!map.is_reachable(3));
        assert_eq!(map.path_to(3), None);
        // One side open: two axis steps, not one diagonal.
        map.compute(2, 2, &[true, true, false, true], 0);
        assert_eq!(map.cost_cells(3), 2.0);
    }

    #[test]
    fn unreachable_cells_are_infinite_and_start_is_settled_even_if_blocked() {
        #[rustfmt::skip]
        let (w, h, passable) = passable_from_picture(&[
            "#.###.",
            "..#.#.",
            "..###.",
        ]);
        let mut map = ReachabilityMap::default();
        map.compute(w, h, &passable, 0);
        assert!(map.cost_cells(w + 3).is_infinite(), "walled-in cell");
        assert!(map.cost_cells(5).is_infinite(), "right column behind the wall");
        assert!(!map.is_reachable(2 * w), "blocked cell");
        assert_eq!(map.reached().len(), 5);
        assert!(close(map.cost_cells(2 * w + 1), 1.0 + SQRT_2));
        assert_eq!(map.cost_cells(usize::MAX), f32::INFINITY);
        // A blocked start is settled with cost 0 and its passable neighbours are entered.
        map.compute(w, h, &passable, 2 * w);
        assert_eq!(map.cost_cells(2 * w), 0.0);
        assert_eq!(map.cost_cells(2 * w + 1), 1.0);
        // Two paths of cost 1 + √2 tie (via (1, 1) or via (0, 1)); (1, 1) is settled first (last
        // in, first out) and an equal cost never replaces its predecessor entry.
        assert_eq!(map.path_to(1), Some(vec![2 * w, w + 1, 1]));
    }

    #[test]
    fn invalid_input_reaches_nothing() {
        let mut map = ReachabilityMap::default();
        map.compute(3, 3, &[true; 8], 0);
        assert!(map.reached().is_empty() && !map.is_reachable(0));
        map.compute(3, 3, &[true; 9], 9);
        assert!(map.reached().is_empty());
        map.compute(0, 3, &[], 0);
        assert!(map.reached().is_empty());
    }

    /// A grid of another shape but as many cells (4 × 6 after 6 × 4) is a new grid: paths are read
    /// with its own width, as from a fresh map.
    #[test]
    fn a_grid_of_the_same_size_and_another_shape_is_a_new_grid() {
        let mut reused = ReachabilityMap::default();
        reused.compute(6, 4, &[true; 24], 0);
        reused.compute(4, 6, &[true; 24], 0);
        let mut fresh = ReachabilityMap::default();
        fresh.compute(4, 6, &[true; 24], 0);
        for goal in 0..24 {
            assert_eq!(reused.path_to(goal), fresh.path_to(goal), "goal {goal}");
            assert_eq!(reused.cost_cells(goal), fresh.cost_cells(goal), "goal {goal}");
        }
        // The far corner of the 4 × 6 grid: three diagonal steps and two up, in some order.
        assert!(close(fresh.cost_cells(23), 3.0 * SQRT_2 + 2.0), "{}", fresh.cost_cells(23));
        assert_eq!(fresh.path_to(23).map(|p| p.len()), Some(6));
    }

    #[test]
    fn matches_binary_heap_dijkstra_on_random_grids_and_is_deterministic() {
        let mut rng = ChaCha8Rng::seed_from_u64(0xd1a);
        let mut map = ReachabilityMap::default();
        for round in 0..60 {
            let (w, h) = (rng.random_range(1..48), rng.random_range(1..48));
            let density = [0.0, 0.1, 0.3, 0.45][round % 4];
            let passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
            let start = rng.random_range(0..w * h);
            map.compute(w, h, &passable, start);
            let expected = reference_costs(w, h, &passable, start);
            for (flat, &want) in expected.iter().enumerate() {
                let got = map.cost_cells(flat);
                assert!(
                    (got.is_infinite() && want.is_infinite()) || (f64::from(got) - want).abs() < 1e-4,
                    "round {round} cell {flat}: {got} vs {want}"
                );
            }
            check_paths(&map, w, &passable);
            // A fresh map gives the same predecessors and order as the reused one.
            let mut other = ReachabilityMap::default();
            other.compute(w, h, &passable, start);
            assert_eq!(other.reached(), map.reached());
            assert!((0..w * h).all(|f| other.predecessor(f) == map.predecessor(f)));
        }
    }
    /// A search stopped at the k-th target settles what the whole search settles below its bound,
    /// with the same costs, predecessors and order, and nothing else; the k closest targets are
    /// the whole search's.
    #[test]
    fn a_stopped_search_is_the_whole_search_below_its_bound() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x16d);
        let (mut whole, mut stopped) = (ReachabilityMap::default(), ReachabilityMap::default());
        let mut stops = 0;
        for round in 0..80 {
            let (w, h) = (rng.random_range(1..40), rng.random_range(1..40));
            let density = [0.0, 0.15, 0.35][round % 3];
            let passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
            let target: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.03)).collect();
            let start = rng.random_range(0..w * h);
            let k = rng.random_range(0..12);
            whole.compute(w, h, &passable, start);
            stopped.compute_until(w, h, &passable, start, |f| target[f as usize], k);
            let bound = stopped.settled_below_cells();
            let reached_targets = whole.reached().iter().filter(|&&f| target[f as usize]).count();
            if reached_targets >= k {
                stops += usize::from(bound.is_finite());
            } else {
                assert!(bound.is_infinite(), "round {round}: fewer targets than asked, the search ends");
            }
            assert_eq!(stopped.reached(), &whole.reached()[..stopped.reached().len()], "round {round}");
            for flat in 0..w * h {
                let (a, b) = (whole.cost_cells(flat), stopped.cost_cells(flat));
                if a < bound {
                    assert_eq!(a, b, "round {round} cell {flat}");
                    assert_eq!(whole.predecessor(flat), stopped.predecessor(flat));
                    assert_eq!(whole.path_to(flat), stopped.path_to(flat));
                } else {
                    assert!(b.is_infinite() && !stopped.is_reachable(flat), "round {round} cell {flat}: {b}");
                }
            }
            let closest = |m: &ReachabilityMap| {
                let mut t: Vec<(f32, usize)> = (0..w * h)
                    .filter(|&f| target[f] && m.is_reachable(f))
                    .map(|f| (m.cost_cells(f), f))
                    .collect();
                t.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                t.truncate(k);
                t
            };
            assert_eq!(closest(&stopped), closest(&whole), "round {round}");
            // Reused after a stop, the map computes a whole search again.
            stopped.compute(w, h, &passable, start);
            assert_eq!(stopped.reached(), whole.reached());
            assert!((0..w * h).all(|f| stopped.cost_cells(f) == whole.cost_cells(f)));
        }
        assert!(stops > 20, "only {stops} searches stopped early");
    }
}
