//! From critical points to segments (Holz et al. 2010, Fig. 7 steps 3–6).
//!
//! * Step 3: every critical point splits the free space into two sides: its critical line (see
//!   `critical`) is drawn as a barrier, and the point's two neighbouring skeleton cells `v_n1`,
//!   `v_n2` (the nearest chain cells on either side that are off the line) seed its two initial
//!   segments.
//! * Step 4: a nearest-neighbour transform assigns every free cell to the closest seed — closest
//!   along the free space (4-connected breadth-first wavefront from all seeds at once, the line
//!   cells blocking it), so that a cell is never given to a critical point behind a wall. Free
//!   cells no wavefront reaches (components without a critical point) form one segment per
//!   4-connected component; the line cells join a neighbouring segment afterwards.
//! * Step 5: the transitions (4-adjacent cells of different segments, not across a critical line)
//!   form the adjacency list.
//! * Step 6: two adjacent segments are merged unless they originate from a common split point
//!   (the set of split points of a merged segment is the union of its parts'), strongest border
//!   first, repeated until nothing changes.
//! * Clean-up (not in the paper): segments smaller than `min_segment_area` join the neighbour they
//!   share the longest border with, smallest first.

use super::critical::CriticalPoint;

const NONE: u32 = u32::MAX;

/// Marks the 8-connected digital segment from `a` to `b` (flat indices of a `width`-wide grid).
pub(crate) fn draw_line(mark: &mut [bool], width: usize, a: usize, b: usize) {
    let (mut x, mut y) = ((a % width) as i64, (a / width) as i64);
    let (x1, y1) = ((b % width) as i64, (b / width) as i64);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        mark[y as usize * width + x as usize] = true;
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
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

/// Segment labels (`0..count`, [`u32::MAX`] off the free space) of the free space `free` of a grid
/// whose border is obstacle, split at `points` (see the module docs).
#[inline(never)]
pub(crate) fn segment_regions(
    free: &[bool],
    free_cells: &[u32],
    width: usize,
    points: &[CriticalPoint],
    min_segment_cells: usize,
) -> (Vec<u32>, u32) {
    let n = free.len();
    // Step 3: critical lines and seeds.
    let mut line = vec![false; n];
    for p in points {
        draw_line(&mut line, width, p.cell as usize, p.line_ends[0] as usize);
        draw_line(&mut line, width, p.cell as usize, p.line_ends[1] as usize);
    }
    let open = |i: usize| free[i] && !line[i];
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
    // Line cells join a labelled 4-neighbour.
    let mut pending: Vec<usize> = free_cells.iter().map(|&i| i as usize).filter(|&i| line[i]).collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut still = Vec::new();
        for &i in &pending {
            let l = offsets4.iter().map(|&o| label[(i as isize + o) as usize]).find(|&l| l != NONE);
            match l {
                Some(l) => label[i] = l,
                None => still.push(i),
            }
        }
        pending = still;
        if pending.len() == before {
            // Isolated line cells (a free component that is all line): own segments.
            for &i in &pending {
                label[i] = origin.len() as u32;
                origin.push(None);
            }
            break;
        }
    }
    // Steps 5 and 6: merge along transitions unless the segments share a split point.
    let initial = origin.len();
    let mut adjacency = borders(&label, free_cells, width, |i| !line[i]);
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
    // Clean-up: tiny segments into the neighbour with the longest border.
    loop {
        let mut area = vec![0usize; initial];
        for &i in free_cells {
            let l = label[i as usize];
            if l != NONE {
                area[l as usize] += 1;
            }
        }
        let mut tiny: Vec<u32> = (0..initial as u32)
            .filter(|&l| area[l as usize] > 0 && area[l as usize] < min_segment_cells)
            .collect();
        if tiny.is_empty() {
            break;
        }
        tiny.sort_by_key(|&l| (area[l as usize], l));
        let border = borders(&label, free_cells, width, |_| true);
        let mut target: Vec<Option<(u32, u32)>> = vec![None; initial]; // (count, neighbour)
        for &((a, b), c) in &border {
            for (x, y) in [(a, b), (b, a)] {
                let t = &mut target[x as usize];
                if t.is_none_or(|(tc, tn)| c > tc || (c == tc && y < tn)) {
                    *t = Some((c, y));
                }
            }
        }
        let mut remap: Vec<u32> = (0..initial as u32).collect();
        let mut any = false;
        for l in tiny {
            if let Some((_, t)) = target[l as usize] {
                // Merge into the neighbour (following earlier merges of this round).
                let mut t = t;
                while remap[t as usize] != t {
                    t = remap[t as usize];
                }
                if t != l {
                    remap[l as usize] = t;
                    any = true;
                }
            }
        }
        if !any {
            break;
        }
        for &i in free_cells {
            let l = &mut label[i as usize];
            if *l == NONE {
                continue;
            }
            let mut t = *l;
            while remap[t as usize] != t {
                t = remap[t as usize];
            }
            *l = t;
        }
    }
    (label, initial as u32)
}
