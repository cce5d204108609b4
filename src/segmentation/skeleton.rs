//! The generalised Voronoi diagram of the free space as a pixel skeleton (Holz et al. 2010,
//! Fig. 7 step 1: "by means of the distance transform and skeletonization").
//!
//! 1. Anchors: the integer medial axis (Hesselink & Roerdink, "Euclidean Skeletons of Digital
//!    Image and Volume Data in Linear Time by the Integer Medial Axis Transform", IEEE TPAMI 2008)
//!    of the free space: of two 4-neighbouring free cells whose nearest obstacle cells lie far
//!    apart, the one nearer the bisector of those obstacle cells. "Far apart" is scale-relative:
//!    the obstacle cells must be at least `anchor_separation_ratio × clearance` and
//!    `anchor_min_separation_m` apart, which keeps the ridges between facing walls (separation
//!    twice the clearance) and drops the branches into the corners of rooms (√2) and towards
//!    bumps in the walls. Local maxima of the clearance (centres of the largest inscribed discs,
//!    e.g. of a square room) are anchors too.
//! 2. Distance-ordered homotopic thinning: free cells are removed in order of increasing clearance
//!    while they are simple (their removal changes neither the 8-connected free space nor the
//!    4-connected obstacles) and not anchors. What remains is homotopic to the free space (one
//!    loop per obstacle island, one tree per component otherwise), centred on the ridge of the
//!    distance transform, and reaches into every room the anchors reach into.
//! 3. A second thinning pass (anchors included, end pixels kept) makes it one cell wide.
//! 4. Spur pruning: a chain from an end pixel to a junction is removed if it is short compared to
//!    the clearance at its junction and does not pass a narrowing (a clearance minimum followed by
//!    a rise: a door into a room), repeated until nothing changes.

use super::NEIGHBOUR_STEP_CELLS;

/// Offsets of the 8 neighbours in circular order E, NE, N, NW, W, SW, S, SE, for a grid of
/// `width` (flat index `y · width + x`).
pub(crate) fn neighbour_offsets(width: usize) -> [isize; 8] {
    let w = width as isize;
    [1, w + 1, w, w - 1, -1, -w - 1, -w, -w + 1]
}

/// Bit `k` of the mask is set if neighbour `k` (circular order of [`neighbour_offsets`]) is set.
#[inline]
pub(crate) fn neighbour_mask(on: &[bool], i: usize, offsets: &[isize; 8]) -> u8 {
    let mut m = 0u8;
    for (k, &o) in offsets.iter().enumerate() {
        if on[(i as isize + o) as usize] {
            m |= 1 << k;
        }
    }
    m
}

/// Whether a foreground pixel with neighbourhood `mask` is simple for 8-connected foreground and
/// 4-connected background: Yokoi's 8-connectivity number
/// `Σ_{k ∈ {E, N, W, S}} (x̄_k − x̄_k · x̄_{k+1} · x̄_{k+2})` equals 1 (x̄ = background).
const fn is_simple_mask(mask: u8) -> bool {
    const fn bg(mask: u8, k: usize) -> i32 {
        ((mask >> (k % 8)) & 1 == 0) as i32
    }
    let mut n = 0;
    let mut k = 0;
    while k < 8 {
        n += bg(mask, k) - bg(mask, k) * bg(mask, k + 1) * bg(mask, k + 2);
        k += 2;
    }
    n == 1
}

const fn simple_table() -> [bool; 256] {
    let mut t = [false; 256];
    let mut m = 0;
    while m < 256 {
        t[m] = is_simple_mask(m as u8);
        m += 1;
    }
    t
}

/// `SIMPLE[mask]`: see [`is_simple_mask`].
pub(crate) static SIMPLE: [bool; 256] = simple_table();

/// Thinning level of a squared clearance: half-cell steps of the clearance.
#[inline]
fn level(sq_dist: u32) -> u16 {
    (2.0 * (sq_dist as f32).sqrt()).min(f32::from(u16::MAX)) as u16
}

/// Integer medial axis anchors (see the module docs). `free` is the (island-filled) free space of
/// a grid whose border cells are all obstacles; `site` and `sq_dist` its feature transform.
pub(crate) fn medial_anchors(
    free: &[bool],
    free_cells: &[u32],
    width: usize,
    site: &[u32],
    sq_dist: &[u32],
    min_separation_cells: f64,
    separation_ratio: f64,
) -> Vec<bool> {
    let n = free.len();
    let mut anchor = vec![false; n];
    let min_sep_sq = min_separation_cells * min_separation_cells;
    let ratio_sq = separation_ratio * separation_ratio;
    let w = width as i64;
    let inv_w = 1.0 / width as f64;
    const SHIFT: f64 = (1u64 << 32) as f64;
    // Offset of a cell's nearest obstacle from the cell, (dx, dy): the flat difference is
    // dy·w + dx with |dx| < w/2 (the grid border is obstacle, so clearances are below w/2).
    let offset = |cell: usize, s: u32| -> (i64, i64) {
        let d = i64::from(s) - cell as i64;
        // Rounded to the nearest integer (shifted positive, so the cast's truncation is a floor).
        let dy = (d as f64 * inv_w + 0.5 + SHIFT) as i64 - SHIFT as i64;
        (d - dy * w, dy)
    };
    let offsets = neighbour_offsets(width);
    let min_peak_sq = (min_separation_cells / 2.0).powi(2);
    for &i in free_cells {
        let i = i as usize;
        let (pdx, pdy) = offset(i, site[i]);
        for (q, qx, qy) in [(i + 1, 1i64, 0i64), (i + width, 0, 1)] {
            if !free[q] || site[q] == site[i] {
                continue;
            }
            // Sites relative to p: f_p = (pdx, pdy), f_q = q + its offset.
            let (odx, ody) = offset(q, site[q]);
            let (fqx, fqy) = (qx + odx, qy + ody);
            let sep_sq = ((pdx - fqx).pow(2) + (pdy - fqy).pow(2)) as f64;
            let r_sq = sq_dist[i].max(sq_dist[q]) as f64;
            if sep_sq < min_sep_sq || sep_sq < ratio_sq * r_sq {
                continue;
            }
            // How far each cell is from the bisector of the two obstacle cells (p at the origin).
            let d2 = |ax: i64, ay: i64, bx: i64, by: i64| (ax - bx).pow(2) + (ay - by).pow(2);
            let gp = d2(0, 0, fqx, fqy) - d2(0, 0, pdx, pdy);
            let gq = d2(qx, qy, pdx, pdy) - d2(qx, qy, fqx, fqy);
            anchor[if gp <= gq { i } else { q }] = true;
        }
        // Centres of locally largest inscribed discs: a square room has no ridge between facing
        // walls, but its centre must still be reached by the skeleton.
        let d = sq_dist[i];
        if d as f64 >= min_peak_sq && offsets.iter().all(|&o| sq_dist[(i as isize + o) as usize] <= d) {
            anchor[i] = true;
        }
    }
    anchor
}

/// Distance-ordered homotopic thinning of `on` (modified in place): cells are visited in order of
/// increasing clearance level and removed while simple; `keep(i, mask)` protects a cell. A
/// removed cell's neighbours are visited again at the current level. `on` must be false on the
/// grid border.
fn ordered_thinning(
    on: &mut [bool],
    width: usize,
    sq_dist: &[u32],
    candidates: &[u32],
    keep: impl Fn(usize, u8) -> bool,
) {
    let offsets = neighbour_offsets(width);
    let lv = |i: usize| level(sq_dist[i]) as usize;
    let levels: Vec<u16> = candidates.iter().map(|&i| level(sq_dist[i as usize])).collect();
    let max_level = levels.iter().copied().max().unwrap_or(0) as usize;
    let mut count = vec![0usize; max_level + 2];
    for &l in &levels {
        count[l as usize + 1] += 1;
    }
    for l in 1..count.len() {
        count[l] += count[l - 1];
    }
    // Candidates sorted by level (stable: by index within a level).
    let mut sorted = vec![0u32; candidates.len()];
    let mut fill = count.clone();
    for (&i, &l) in candidates.iter().zip(&levels) {
        sorted[fill[l as usize]] = i;
        fill[l as usize] += 1;
    }
    let mut again: Vec<u32> = Vec::new();
    for cur in 0..=max_level {
        again.clear();
        let mut k = count[cur];
        let end = count[cur + 1];
        let mut a = 0;
        loop {
            let i = if k < end {
                k += 1;
                sorted[k - 1] as usize
            } else if a < again.len() {
                a += 1;
                again[a - 1] as usize
            } else {
                break;
            };
            if !on[i] {
                continue;
            }
            let mask = neighbour_mask(on, i, &offsets);
            if !SIMPLE[mask as usize] || keep(i, mask) {
                continue;
            }
            on[i] = false;
            for &o in &offsets {
                let q = (i as isize + o) as usize;
                if on[q] && lv(q) <= cur {
                    again.push(q as u32);
                }
            }
        }
    }
}

/// Parameters of [`skeletonize`], in cells.
pub(crate) struct SkeletonParams {
    pub anchor_min_separation_cells: f64,
    pub anchor_separation_ratio: f64,
    pub spur_length_factor: f64,
    pub spur_min_length_cells: f64,
    pub spur_rise_cells: f64,
    pub spur_rise_ratio: f64,
    pub max_prune_rounds: usize,
}

/// The one-cell-wide, 8-connected, pruned skeleton of `free` (see the module docs), as a mask over
/// the grid and as the ascending list of its cells. `free` must be false on the grid border;
/// `free_cells` lists its free cells, ascending.
pub(crate) fn skeletonize(
    free: &[bool],
    free_cells: &[u32],
    width: usize,
    site: &[u32],
    sq_dist: &[u32],
    p: &SkeletonParams,
) -> (Vec<bool>, Vec<u32>) {
    let anchor = medial_anchors(
        free,
        free_cells,
        width,
        site,
        sq_dist,
        p.anchor_min_separation_cells,
        p.anchor_separation_ratio,
    );
    let mut on = free.to_vec();
    let mut candidates: Vec<u32> = Vec::new();
    let mut anchors: Vec<u32> = Vec::new();
    for &i in free_cells {
        let i = i as usize;
        if anchor[i] {
            anchors.push(i as u32);
        } else {
            candidates.push(i as u32);
        }
    }
    ordered_thinning(&mut on, width, sq_dist, &candidates, |i, _| anchor[i]);
    // Anchors were never candidates; now thin everything that is left to one cell, keeping ends.
    let kept: Vec<u32> = candidates.iter().copied().filter(|&i| on[i as usize]).collect();
    let mut skeleton = super::merge_sorted(&kept, &anchors);
    let thin = |on: &mut Vec<bool>, skeleton: &mut Vec<u32>| {
        ordered_thinning(on, width, sq_dist, skeleton, |_, mask| mask.count_ones() < 2);
        skeleton.retain(|&i| on[i as usize]);
    };
    thin(&mut on, &mut skeleton);
    for _ in 0..p.max_prune_rounds {
        if !prune_spurs(&mut on, &skeleton, width, sq_dist, p) {
            break;
        }
        skeleton.retain(|&i| on[i as usize]);
        thin(&mut on, &mut skeleton);
    }
    (on, skeleton)
}

/// One round of spur pruning (see the module docs); whether anything was removed.
fn prune_spurs(on: &mut [bool], skeleton: &[u32], width: usize, sq_dist: &[u32], p: &SkeletonParams) -> bool {
    let offsets = neighbour_offsets(width);
    let degree = |on: &[bool], i: usize| neighbour_mask(on, i, &offsets).count_ones();
    let ends: Vec<usize> =
        skeleton.iter().map(|&i| i as usize).filter(|&i| on[i] && degree(on, i) == 1).collect();
    let mut changed = false;
    let mut chain: Vec<usize> = Vec::new();
    for e in ends {
        if !on[e] || degree(on, e) != 1 {
            continue;
        }
        chain.clear();
        chain.push(e);
        let mut length = 0.0;
        let mut junction = None;
        let (mut prev, mut cur) = (usize::MAX, e);
        loop {
            let mut next = None;
            let mut forward = 0;
            for (k, &o) in offsets.iter().enumerate() {
                let q = (cur as isize + o) as usize;
                if on[q] && q != prev && !chain[chain.len().saturating_sub(3)..].contains(&q) {
                    forward += 1;
                    if next.is_none() {
                        next = Some((q, NEIGHBOUR_STEP_CELLS[k]));
                    }
                }
            }
            if cur != e && degree(on, cur) >= 3 || forward > 1 {
                junction = Some(cur);
                chain.pop();
                break;
            }
            let Some((q, step)) = next else { break };
            length += step;
            prev = cur;
            cur = q;
            chain.push(q);
        }
        let Some(j) = junction else { continue }; // an isolated chain: keep it
        let clearance = |i: usize| (sq_dist[i] as f64).sqrt();
        let r_j = clearance(j);
        if length >= p.spur_length_factor * r_j + p.spur_min_length_cells {
            continue;
        }
        // A narrowing followed by a rise (walking from the junction to the end) is a door.
        let mut min_c = r_j;
        let mut rise = 0.0f64;
        for &i in chain.iter().rev() {
            let c = clearance(i);
            min_c = min_c.min(c);
            rise = rise.max(c - min_c);
        }
        if rise >= p.spur_rise_cells.max(p.spur_rise_ratio * min_c) {
            continue;
        }
        for &i in &chain {
            on[i] = false;
        }
        changed = true;
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: foreground 8-components among the neighbours = 1 and background 4-components
    /// 4-adjacent to the centre = 1.
    fn simple_brute(mask: u8) -> bool {
        // 3x3 grid, centre (1,1); neighbour k at these coordinates.
        let pos = [(2, 1), (2, 2), (1, 2), (0, 2), (0, 1), (0, 0), (1, 0), (2, 0)];
        let mut g = [[false; 3]; 3];
        for (k, &(x, y)) in pos.iter().enumerate() {
            g[y][x] = mask >> k & 1 == 1;
        }
        let comps = |fg: bool, eight: bool, need_4adj: bool| {
            let mut seen = [[false; 3]; 3];
            let mut count = 0;
            for &(sx, sy) in &pos {
                if g[sy][sx] != fg || seen[sy][sx] {
                    continue;
                }
                let mut stack = vec![(sx, sy)];
                seen[sy][sx] = true;
                let mut touches = false;
                while let Some((x, y)) = stack.pop() {
                    if (x == 1) ^ (y == 1) {
                        touches = true;
                    }
                    for (dx, dy) in
                        [(-1i32, 0i32), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]
                    {
                        if !eight && dx != 0 && dy != 0 {
                            continue;
                        }
                        let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                        if !(0..3).contains(&nx) || !(0..3).contains(&ny) || (nx, ny) == (1, 1) {
                            continue;
                        }
                        let (nx, ny) = (nx as usize, ny as usize);
                        if g[ny][nx] == fg && !seen[ny][nx] {
                            seen[ny][nx] = true;
                            stack.push((nx, ny));
                        }
                    }
                }
                if !need_4adj || touches {
                    count += 1;
                }
            }
            count
        };
        comps(true, true, false) == 1 && comps(false, false, true) == 1
    }

    #[test]
    fn simple_table_matches_brute_force() {
        for m in 0..=255u8 {
            assert_eq!(SIMPLE[m as usize], simple_brute(m), "mask {m:08b}");
        }
    }
}
