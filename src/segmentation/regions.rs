//! From critical points to segments (Holz et al. 2010, Fig. 7 steps 3–6).
//!
//! * Step 3: every critical point splits the free space into two sides: its critical line (see
//!   `critical`) is drawn as a barrier, and the point's two neighbouring skeleton cells `v_n1`,
//!   `v_n2` (the nearest chain cells on either side that are off the line) seed its two initial
//!   segments.
//! * Step 4: a nearest-neighbour transform assigns every free cell to the closest seed — closest
//!   along the free space (a 4-connected breadth-first wavefront from all seeds at once over the
//!   passable cells, which the line cells block), so that a cell is never given to a critical
//!   point behind a wall. Passable cells no wavefront reaches (components without a critical
//!   point) form one segment per 4-connected component. The remaining free cells (line cells, and
//!   cells below the passage clearance: the cracks and slits a room does not connect through)
//!   join the nearest labelled cell afterwards, and free components with no passable cell get a
//!   segment each.
//! * Step 5: the transitions (4-adjacent passable cells of different segments, neither on a
//!   critical line) form the adjacency list.
//! * Step 6: two adjacent segments are merged unless they originate from a common split point
//!   (the set of split points of a merged segment is the union of its parts'), longest border
//!   first, repeated until nothing changes.
//! * Clean-up (not in the paper): segments smaller than `min_segment_area` join the neighbour they
//!   share the longest border with (critical lines no longer count), smallest first, repeated
//!   until none is left that has a neighbour.

use super::critical::CriticalPoint;

const NONE: u32 = u32::MAX;
/// Marks a provisional label while the leftover free cells are seeded.
const PENDING: u32 = 1 << 31;

/// Marks the 8-connected digital segment from `a` to `b` (flat indices of a `width`-wide grid).
pub(crate) fn draw_line(mark: &mut [bool], width: usize, a: usize, b: usize) {
    let (x0, y0) = ((a % width) as i64, (a / width) as i64);
    let (x1, y1) = ((b % width) as i64, (b / width) as i64);
    crate::grid::for_each_cell_on_line((x0, y0), (x1, y1), |x, y| {
        mark[y as usize * width + x as usize] = true
    });
}

struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect() }
    }
    fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let p = self.parent[a as usize];
            self.parent[a as usize] = self.parent[p as usize];
            a = p;
        }
        a
    }
}

/// Counts of 4-adjacent cell pairs between different labels, as sorted `((a, b), count)`, a < b.
/// Only cells with `include(i)` count.
fn borders(
    label: &[u32],
    cells: &[u32],
    width: usize,
    include: impl Fn(usize) -> bool,
) -> Vec<((u32, u32), u32)> {
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let n = label.len();
    for &i in cells {
        let i = i as usize;
        let a = label[i];
        if a == NONE || !include(i) {
            continue;
        }
        for q in [i + 1, i + width] {
            if q >= n {
                continue;
            }
            let b = label[q];
            if b != NONE && b != a && include(q) {
                pairs.push((a.min(b), a.max(b)));
            }
        }
    }
    pairs.sort_unstable();
    let mut out: Vec<((u32, u32), u32)> = Vec::new();
    for p in pairs {
        match out.last_mut() {
            Some((q, c)) if *q == p => *c += 1,
            _ => out.push((p, 1)),
        }
    }
    out
}

/// Which critical points separate anything: those whose two seeds (see the module docs) lie in
/// different 4-connected components of the free space minus all critical lines. A point whose
/// sides stay connected round its line (a single cut of a loop round a table) would only split a
/// room into two segments its own rule can never merge; dropping it changes no component.
/// `passable` are the free cells with the minimum passage clearance.
pub(crate) fn separating(
    passable: &[bool],
    free_cells: &[u32],
    width: usize,
    points: &[CriticalPoint],
) -> Vec<bool> {
    let n = passable.len();
    let mut line = vec![false; n];
    for p in points {
        draw_line(&mut line, width, p.cell as usize, p.line_ends[0] as usize);
        draw_line(&mut line, width, p.cell as usize, p.line_ends[1] as usize);
    }
    let open = |i: usize| passable[i] && !line[i];
    let mut comp = vec![NONE; n];
    let offsets4 = [1isize, width as isize, -1, -(width as isize)];
    let mut stack = Vec::new();
    let mut next = 0u32;
    for &start in free_cells {
        let start = start as usize;
        if comp[start] != NONE || !open(start) {
            continue;
        }
        comp[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            for &o in &offsets4 {
                let q = (i as isize + o) as usize;
                if comp[q] == NONE && open(q) {
                    comp[q] = next;
                    stack.push(q);
                }
            }
        }
        next += 1;
    }
    points
        .iter()
        .map(|p| {
            let seed =
                |side: &[u32]| side.iter().copied().find(|&c| open(c as usize)).map(|c| comp[c as usize]);
            match (seed(&p.sides[0]), seed(&p.sides[1])) {
                (Some(a), Some(b)) => a != b,
                _ => false,
            }
        })
        .collect()
}

/// Segment labels ([`u32::MAX`] off the free space; the labels themselves are sparse) of the free
/// space `free` of a grid whose border is obstacle, with `passable` cells, split at `points` (see
/// the module docs). `free_cells` lists the free cells, ascending.
pub(crate) fn segment_regions(
    free: &[bool],
    passable: &[bool],
    free_cells: &[u32],
    width: usize,
    points: &[CriticalPoint],
    min_segment_cells: usize,
) -> Vec<u32> {
    let n = free.len();
    // Step 3: critical lines and seeds.
    let mut line = vec![false; n];
    for p in points {
        draw_line(&mut line, width, p.cell as usize, p.line_ends[0] as usize);
        draw_line(&mut line, width, p.cell as usize, p.line_ends[1] as usize);
    }
    let open = |i: usize| passable[i] && !line[i];
    let mut label = vec![NONE; n];
    let mut origin: Vec<Option<u32>> = Vec::new(); // split point of each initial segment
    let mut queue: Vec<u32> = Vec::new();
    for (k, p) in points.iter().enumerate() {
        let seeds: Vec<Option<u32>> =
            p.sides.iter().map(|side| side.iter().copied().find(|&c| open(c as usize))).collect();
        if let [Some(a), Some(b)] = seeds[..] {
            if label[a as usize] != NONE || label[b as usize] != NONE {
                continue;
            }
            for s in [a, b] {
                label[s as usize] = origin.len() as u32;
                origin.push(Some(k as u32));
                queue.push(s);
            }
        }
    }
    // Step 4: the wavefront from all seeds (nearest-neighbour transform along the free space).
    let offsets4 = [1isize, width as isize, -1, -(width as isize)];
    let flood = |label: &mut [u32], queue: &mut Vec<u32>| {
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            let l = label[i];
            for &o in &offsets4 {
                let q = (i as isize + o) as usize;
                if label[q] == NONE && open(q) {
                    label[q] = l;
                    queue.push(q as u32);
                }
            }
        }
    };
    flood(&mut label, &mut queue);
    for &i in free_cells {
        let i = i as usize;
        if label[i] == NONE && open(i) {
            label[i] = origin.len() as u32;
            origin.push(None);
            queue.clear();
            queue.push(i as u32);
            flood(&mut label, &mut queue);
        }
    }
    // The other free cells (critical lines, cells below the passage clearance) join the nearest
    // labelled cell (breadth-first from the labelled ones next to them); free components without
    // any passable cell get their own.
    queue.clear();
    for &i in free_cells {
        let i = i as usize;
        if label[i] != NONE {
            continue;
        }
        if let Some(l) = offsets4
            .iter()
            .map(|&o| label[(i as isize + o) as usize])
            .find(|&l| l != NONE && l & PENDING == 0)
        {
            // Provisional: settled below in queue order.
            queue.push(i as u32);
            label[i] = l | PENDING;
        }
    }
    for &i in &queue {
        label[i as usize] &= !PENDING;
    }
    let mut head = 0;
    let mut cursor = 0;
    loop {
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            for &o in &offsets4 {
                let q = (i as isize + o) as usize;
                if label[q] == NONE && free[q] {
                    label[q] = label[i];
                    queue.push(q as u32);
                }
            }
        }
        while cursor < free_cells.len() && label[free_cells[cursor] as usize] != NONE {
            cursor += 1;
        }
        match free_cells.get(cursor).map(|&i| i as usize) {
            Some(i) => {
                label[i] = origin.len() as u32;
                origin.push(None);
                queue.push(i as u32);
            }
            None => break,
        }
    }
    // Steps 5 and 6: merge along transitions unless the segments share a split point.
    let initial = origin.len();
    let mut adjacency = borders(&label, free_cells, width, open);
    adjacency.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut uf = UnionFind::new(initial);
    let mut splits: Vec<Vec<u32>> = origin.iter().map(|o| o.iter().copied().collect()).collect();
    loop {
        let mut merged = false;
        for &((a, b), _) in &adjacency {
            let (ra, rb) = (uf.find(a), uf.find(b));
            if ra == rb {
                continue;
            }
            let (sa, sb) = (&splits[ra as usize], &splits[rb as usize]);
            if sa.iter().any(|s| sb.binary_search(s).is_ok()) {
                continue;
            }
            let (keep, gone) = (ra.min(rb), ra.max(rb));
            let mut union = std::mem::take(&mut splits[gone as usize]);
            union.extend_from_slice(&splits[keep as usize]);
            union.sort_unstable();
            union.dedup();
            splits[keep as usize] = union;
            uf.parent[gone as usize] = keep;
            merged = true;
        }
        if !merged {
            break;
        }
    }
    for &i in free_cells {
        let l = &mut label[i as usize];
        if *l != NONE {
            *l = uf.find(*l);
        }
    }
    // Clean-up: tiny segments into the neighbour with the longest border, smallest first, on the
    // region adjacency graph (borders of merged segments add up).
    let mut area = vec![0usize; initial];
    for &i in free_cells {
        area[label[i as usize] as usize] += 1;
    }
    let mut graph: Vec<Vec<(u32, u32)>> = vec![Vec::new(); initial]; // (neighbour, border) sorted
    for ((a, b), c) in borders(&label, free_cells, width, |_| true) {
        graph[a as usize].push((b, c));
        graph[b as usize].push((a, c));
    }
    for g in &mut graph {
        g.sort_unstable();
    }
    let mut merged_into: Vec<u32> = (0..initial as u32).collect();
    loop {
        let smallest = (0..initial)
            .filter(|&l| area[l] > 0 && area[l] < min_segment_cells && !graph[l].is_empty())
            .min_by_key(|&l| (area[l], l));
        let Some(l) = smallest else { break };
        let &(t, _) = graph[l].iter().max_by_key(|&&(n, c)| (c, std::cmp::Reverse(n))).expect("a neighbour");
        let t = t as usize;
        // Merge l into t: areas, and l's borders become t's (the l–t border disappears).
        area[t] += area[l];
        area[l] = 0;
        merged_into[l] = t as u32;
        let edges = std::mem::take(&mut graph[l]);
        for (n, c) in edges {
            let n = n as usize;
            graph[n].retain(|&(m, _)| m as usize != l);
            if n == t {
                continue;
            }
            match graph[t].binary_search_by_key(&(n as u32), |&(m, _)| m) {
                Ok(k) => graph[t][k].1 += c,
                Err(k) => graph[t].insert(k, (n as u32, c)),
            }
            match graph[n].binary_search_by_key(&(t as u32), |&(m, _)| m) {
                Ok(k) => graph[n][k].1 += c,
                Err(k) => graph[n].insert(k, (t as u32, c)),
            }
        }
    }
    let root = |mut l: u32| {
        while merged_into[l as usize] != l {
            l = merged_into[l as usize];
        }
        l
    };
    let roots: Vec<u32> = (0..initial as u32).map(root).collect();
    for &i in free_cells {
        let l = &mut label[i as usize];
        *l = roots[*l as usize];
    }
    label
}
