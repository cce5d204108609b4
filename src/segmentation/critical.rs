//! The topological graph of the skeleton and its critical points (Holz et al. 2010, sec. 2.4 and
//! Fig. 7 step 2).
//!
//! # Graph
//!
//! The degree of a skeleton cell is its number of 8-neighbours on the skeleton. Cells of degree
//! ≥ 3 are junction cells; 8-connected junction cells form one **junction node**. Cells of degree 1
//! are **end nodes**. Cells of degree 2 form **chains** between two nodes. A cycle of degree-2
//! cells with no node on it (a loop round an island with nothing attached) gets one virtual node,
//! at its cell of largest clearance.
//!
//! # Critical points
//!
//! The paper defines a critical point as a node of degree 2 that is a local minimum of clearance
//! and is adjacent to a junction node, or adjacent to a node that is adjacent to a junction node.
//! On a pixel skeleton every chain cell has degree 2, so "node" and "adjacent" need a meaning.
//! Here the nodes of a chain are its two end nodes plus its **clearance minima**, and "adjacent"
//! means consecutive along the chain:
//!
//! * a clearance minimum is a run of equal clearance on a chain (its middle cell is the candidate)
//!   whose clearance is lower than every other chain cell within `window(c)` along the chain (an
//!   equal value earlier on the chain wins), where `window(c) = local_min_window_factor · c +
//!   local_min_window_min` grows with the clearance `c` (a door must be the narrowest place over a
//!   few door widths). It must also be **significant**: on both sides, within `depth_window(c)`, the
//!   clearance rises to at least `depth_ratio · c` and by at least `depth_min` (the node clearance
//!   counts where the chain ends first). Its clearance must lie within
//!   `[min_passage_clearance, max_critical_clearance]`.
//! * walking along the chain from a minimum, the next node is the next minimum or the chain's end
//!   node. A minimum is critical if it reaches a junction node within `max_junction_hops` such
//!   steps (2 in Holz et al.; 1 is the rule of Wurm et al. 2008). So the first two minima next to
//!   every junction are kept and the inner minima of a long corridor are dropped, as Wurm et al.
//!   intended.
//! * the chain-end nodes all count as junction nodes. The unpruned Voronoi diagram has a junction
//!   wherever the pruned skeleton ends (the corner branches of a room meet at its centre, those of
//!   a dead end at its end wall), and at the widest place of a loop round an island (its rooms);
//!   the spurs are pruned here, so their roots are where the junctions were.
//! * of two critical points closer than `min_critical_spacing_factor ×` the larger clearance, the
//!   one with the lower clearance stays (the same door seen from two chains that meet in it).
//!
//! The critical line of a critical point joins its nearest obstacle cell, through the point, to the
//! nearest obstacle cell on the opposite side (the half-plane facing away from the first).

use super::NEIGHBOUR_STEP_CELLS;
use super::feature_transform::FeatureTransform;
use super::skeleton::{neighbour_mask, neighbour_offsets};

/// Parameters of [`critical_points`], in cells.
pub(crate) struct CriticalParams {
    pub local_min_window_factor: f64,
    pub local_min_window_min_cells: f64,
    pub depth_window_factor: f64,
    pub depth_window_min_cells: f64,
    pub depth_ratio: f64,
    pub depth_min_cells: f64,
    pub min_clearance_cells: f64,
    pub max_clearance_cells: f64,
    pub max_junction_hops: u32,
    pub min_spacing_factor: f64,
}

/// A chain of degree-2 cells between two nodes, given by the node cells it attaches to.
#[derive(Debug, Clone)]
pub(crate) struct Chain {
    pub cells: Vec<u32>,
    pub start: u32,
    pub end: u32,
}

/// A critical point with its critical line.
#[derive(Debug, Clone)]
pub(crate) struct CriticalPoint {
    pub cell: u32,
    pub clearance_cells: f64,
    /// The two obstacle cells the critical line joins through `cell`.
    pub line_ends: [u32; 2],
    /// Chain cells on either side of the point, nearest first (the paper's two neighbouring nodes
    /// `v_n1`, `v_n2` that seed the point's two segments).
    pub sides: [Vec<u32>; 2],
}

/// Degrees of the skeleton cells `skeleton` of the mask `on` (0 off the skeleton).
pub(crate) fn degrees(on: &[bool], skeleton: &[u32], width: usize) -> Vec<u8> {
    let offsets = neighbour_offsets(width);
    let mut deg = vec![0u8; on.len()];
    for &i in skeleton {
        deg[i as usize] = neighbour_mask(on, i as usize, &offsets).count_ones() as u8;
    }
    deg
}

/// The chains of the skeleton `on` (cells `skeleton`, ascending; degrees `deg`), in a deterministic
/// order: from every node cell in ascending order, then the node-less cycles.
pub(crate) fn chains(on: &[bool], skeleton: &[u32], deg: &[u8], sq_dist: &[u32], width: usize) -> Vec<Chain> {
    let offsets = neighbour_offsets(width);
    let is_node = |i: usize| deg[i] != 2;
    let mut visited = vec![false; on.len()];
    let mut out = Vec::new();
    // Walks from the node cell `from` into the degree-2 cell `first` until a node cell is reached.
    let walk = |visited: &mut [bool], from: usize, first: usize| -> Option<(Vec<u32>, usize)> {
        let mut cells = Vec::new();
        let (mut prev, mut cur) = (from, first);
        loop {
            visited[cur] = true;
            cells.push(cur as u32);
            let next = offsets.iter().map(|&o| (cur as isize + o) as usize).find(|&r| on[r] && r != prev)?;
            if is_node(next) {
                return Some((cells, next));
            }
            if visited[next] {
                return None;
            }
            prev = cur;
            cur = next;
        }
    };
    for &n in skeleton {
        let n = n as usize;
        if !is_node(n) {
            continue;
        }
        for &o in &offsets {
            let q = (n as isize + o) as usize;
            if !on[q] || is_node(q) || visited[q] {
                continue;
            }
            if let Some((cells, end)) = walk(&mut visited, n, q) {
                out.push(Chain { cells, start: n as u32, end: end as u32 });
            }
        }
    }
    // Node-less cycles: a virtual node at the widest cell (the first of the widest).
    for &c in skeleton {
        let c = c as usize;
        if visited[c] || is_node(c) {
            continue;
        }
        let mut cycle = vec![c];
        visited[c] = true;
        let (mut prev, mut cur) = (usize::MAX, c);
        while let Some(next) =
            offsets.iter().map(|&o| (cur as isize + o) as usize).find(|&r| on[r] && r != prev && !visited[r])
        {
            visited[next] = true;
            cycle.push(next);
            prev = cur;
            cur = next;
        }
        let widest =
            (0..cycle.len()).max_by_key(|&k| (sq_dist[cycle[k] as usize], std::cmp::Reverse(cycle[k])));
        let Some(k) = widest else { continue };
        cycle.rotate_left(k);
        let node = cycle[0];
        out.push(Chain {
            cells: cycle[1..].iter().map(|&i| i as u32).collect(),
            start: node as u32,
            end: node as u32,
        });
    }
    out.retain(|c| !c.cells.is_empty());
    out
}

/// Clearance minima of a chain (see the module docs): indices into `chain.cells`.
fn chain_minima(
    chain: &Chain,
    sq_dist: &[u32],
    start_clearance: f64,
    end_clearance: f64,
    width: usize,
    p: &CriticalParams,
) -> Vec<usize> {
    let cells = &chain.cells;
    let n = cells.len();
    let c: Vec<f64> = cells.iter().map(|&i| f64::from(sq_dist[i as usize]).sqrt()).collect();
    // Arc length along the chain, from the start node.
    let mut s = Vec::with_capacity(n);
    let mut acc = 0.0;
    for k in 0..n {
        if k > 0 {
            let (a, b) = (cells[k - 1] as usize, cells[k] as usize);
            let diagonal = a % width != b % width && a / width != b / width;
            acc += if diagonal { NEIGHBOUR_STEP_CELLS[1] } else { 1.0 };
        }
        s.push(acc);
    }
    let total = acc;
    let mut out = Vec::new();
    let mut a = 0;
    while a < n {
        let v = c[a];
        let mut b = a;
        while b + 1 < n && c[b + 1] == v {
            b += 1;
        }
        let run = (a, b);
        a = b + 1;
        if v < p.min_clearance_cells || v > p.max_clearance_cells {
            continue;
        }
        let window = p.local_min_window_factor * v + p.local_min_window_min_cells;
        let depth = p.depth_window_factor * v + p.depth_window_min_cells;
        let (ra, rb) = run;
        // Backwards: nothing lower or equal within the window.
        let mut ok = true;
        let mut back_max = f64::NEG_INFINITY;
        let reach = window.max(depth);
        let mut k = ra;
        while k > 0 && s[ra] - s[k - 1] <= reach {
            k -= 1;
            let d = s[ra] - s[k];
            if d <= window && c[k] <= v {
                ok = false;
                break;
            }
            if d <= depth {
                back_max = back_max.max(c[k]);
            }
        }
        if !ok {
            continue;
        }
        if s[ra] + 1.0 <= reach {
            if s[ra] + 1.0 <= window && start_clearance < v {
                continue;
            }
            if s[ra] + 1.0 <= depth {
                back_max = back_max.max(start_clearance);
            }
        }
        let mut fwd_max = f64::NEG_INFINITY;
        let mut k = rb;
        while k + 1 < n && s[k + 1] - s[rb] <= reach {
            k += 1;
            let d = s[k] - s[rb];
            if d <= window && c[k] < v {
                ok = false;
                break;
            }
            if d <= depth {
                fwd_max = fwd_max.max(c[k]);
            }
        }
        if !ok {
            continue;
        }
        if total - s[rb] + 1.0 <= reach {
            if total - s[rb] + 1.0 <= window && end_clearance < v {
                continue;
            }
            if total - s[rb] + 1.0 <= depth {
                fwd_max = fwd_max.max(end_clearance);
            }
        }
        let rises = |m: f64| m >= p.depth_ratio * v && m - v >= p.depth_min_cells;
        if rises(back_max) && rises(fwd_max) {
            out.push((ra + rb) / 2);
        }
    }
    out
}

/// The critical points of the skeleton `on` (cells `skeleton`, degrees `deg`) of the free space
/// `free` (island-filled; `ft` its feature transform) — see the module docs. Sorted by cell index.
pub(crate) fn critical_points(
    on: &[bool],
    skeleton: &[u32],
    deg: &[u8],
    free: &[bool],
    width: usize,
    ft: &FeatureTransform,
    p: &CriticalParams,
) -> Vec<CriticalPoint> {
    let (sq_dist, site) = (&ft.sq_dist[..], &ft.site[..]);
    let chains = chains(on, skeleton, deg, sq_dist, width);
    let clearance = |i: usize| f64::from(sq_dist[i]).sqrt();
    let mut found: Vec<(f64, u32, usize, usize)> = Vec::new(); // (clearance, cell, chain, index)
    for (ci, chain) in chains.iter().enumerate() {
        let (cs, ce) = (clearance(chain.start as usize), clearance(chain.end as usize));
        let minima = chain_minima(chain, sq_dist, cs, ce, width, p);
        let k = minima.len();
        let hops = p.max_junction_hops as usize;
        for (m, &idx) in minima.iter().enumerate() {
            // Both chain ends are junction nodes (see the module docs): hops to either end.
            if m < hops || k - m <= hops {
                let cell = chain.cells[idx];
                found.push((clearance(cell as usize), cell, ci, idx));
            }
        }
    }
    // Spacing: lowest clearance first.
    found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut kept: Vec<(f64, u32, usize, usize)> = Vec::new();
    let xy = |i: u32| ((i as usize % width) as f64, (i as usize / width) as f64);
    for f in found {
        let (x, y) = xy(f.1);
        let close = kept.iter().any(|k| {
            let (kx, ky) = xy(k.1);
            let d = ((kx - x).powi(2) + (ky - y).powi(2)).sqrt();
            d < p.min_spacing_factor * k.0.max(f.0)
        });
        if !close {
            kept.push(f);
        }
    }
    kept.sort_by_key(|k| k.1);
    let height = free.len() / width;
    let mut out = Vec::new();
    for (cl, cell, ci, idx) in kept {
        let first = site[cell as usize];
        let Some(second) = opposite_obstacle(free, width, height, cell as usize, first as usize, cl) else {
            continue;
        };
        let cells = &chains[ci].cells;
        let before: Vec<u32> = cells[..idx].iter().rev().take(SIDE_CELLS).copied().collect();
        let after: Vec<u32> = cells[idx + 1..].iter().take(SIDE_CELLS).copied().collect();
        out.push(CriticalPoint {
            cell,
            clearance_cells: cl,
            line_ends: [first, second as u32],
            sides: [before, after],
        });
    }
    out
}

/// How many chain cells on each side of a critical point may seed its segments (the nearest that
/// is not on the critical line is used).
const SIDE_CELLS: usize = 8;

/// The nearest obstacle cell (of `!free`) to `c` in the half-plane facing away from the obstacle
/// cell `first`, searched within `1.5 · clearance + 3` cells.
fn opposite_obstacle(
    free: &[bool],
    width: usize,
    height: usize,
    c: usize,
    first: usize,
    clearance: f64,
) -> Option<usize> {
    let (cx, cy) = ((c % width) as i64, (c / width) as i64);
    let (fx, fy) = ((first % width) as i64 - cx, (first / width) as i64 - cy);
    let r = (1.5 * clearance).ceil() as i64 + 3;
    let mut best: Option<(i64, usize)> = None;
    for y in (cy - r).max(0)..=(cy + r).min(height as i64 - 1) {
        for x in (cx - r).max(0)..=(cx + r).min(width as i64 - 1) {
            let i = y as usize * width + x as usize;
            if free[i] {
                continue;
            }
            let (dx, dy) = (x - cx, y - cy);
            if dx * fx + dy * fy >= 0 {
                continue;
            }
            let d = dx * dx + dy * dy;
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
    }
    best.map(|(_, i)| i)
}
