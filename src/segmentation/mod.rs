//! Map segmentation into rooms at the critical points of the Voronoi diagram of the free space
//! (Holz et al. 2010, sec. 2.4 and Fig. 7; after Thrun 1998 and Wurm et al. 2008).
//!
//! [`segment`] runs the paper's six steps on a free mask in grid order:
//!
//! 1. **Voronoi diagram** ([`VoronoiGraph`]): the skeleton of the free space from its exact
//!    Euclidean feature transform — integer-medial-axis and inscribed-disc anchors,
//!    distance-ordered homotopic thinning to one cell width (8-connected), short spurs pruned
//!    (`skeleton.rs`).
//! 2. **Critical points**: significant clearance minima of degree 2 that are adjacent to a junction
//!    node or to a node adjacent to a junction node, "adjacent" meaning consecutive along the
//!    skeleton among junctions, ends and clearance minima (`critical.rs` spells the interpretation
//!    out).
//! 3. Each critical point seeds **two segments**, one on each side of its critical line (the line
//!    through the point joining its two closest obstacle cells), at its two neighbouring skeleton
//!    cells.
//! 4. A **nearest-neighbour transform** gives every free cell to the nearest seed, measured along
//!    the free space (a wavefront the critical lines block).
//! 5. The **transitions** between segments form an adjacency list, and
//! 6. adjacent segments **merge** unless they originate from a common split point, until nothing
//!    changes (`regions.rs`); then segments below [`SegmentationParams::min_segment_area_m2`] join
//!    their longest-bordering neighbour.
//!
//! What the paper leaves open, decided here and documented at the parameters: obstacle islands up
//! to [`SegmentationParams::max_island_area_m2`] (chair legs, clutter, scan specks) are ignored
//! when the skeleton is built; only cells with [`SegmentationParams::min_passage_clearance_m`] are
//! passable (the skeleton covers them, segments connect through them); clearance minima must be
//! significant (the clearance rises on both sides) and at most
//! [`SegmentationParams::max_critical_clearance_m`].
//!
//! The work is done on the bounding box of the free cells plus a one-cell obstacle border (the
//! outside of the grid is an obstacle). Every free cell gets a segment; a free component without a
//! critical point is one segment (tiny free specks inside walls too). Deterministic; only `map_files` (the `explore segment` and `segment-eval` pipelines) reads and writes files.
//!
//! [`score_against_ground_truth`] scores labels like the ipa room-segmentation benchmark;
//! [`render_segments_png`] and [`render_voronoi_png`] draw Fig. 6-style pictures.

mod critical;
mod feature_transform;
mod map_files;
mod regions;
mod render;
mod score;
mod skeleton;

pub use map_files::{
    FileProblem, MapSegmentation, RunFile, SEGMENTS_JSON_FILE, SEGMENTS_PNG_FILE, SegmentRunError,
    SegmentationEval, VORONOI_PNG_FILE, WrittenSegmentation, evaluate_map_segmentation, segment_map_file,
    write_map_segmentation,
};
pub use render::{RenderError, render_segments_png, render_voronoi_png, segment_colour};
pub use score::{
    GT_FREE_ABOVE_GREY, MIN_REGION_PIXELS, SegmentationScore, ground_truth_rooms, score_against_ground_truth,
    score_labels,
};

use serde::{Deserialize, Serialize};

/// Step lengths to the 8 neighbours in the circular order E, NE, N, NW, W, SW, S, SE.
pub(crate) const NEIGHBOUR_STEP_CELLS: [f64; 8] = [
    1.0,
    std::f64::consts::SQRT_2,
    1.0,
    std::f64::consts::SQRT_2,
    1.0,
    std::f64::consts::SQRT_2,
    1.0,
    std::f64::consts::SQRT_2,
];

/// Obstacle islands up to this area are ignored by the skeleton (m²). Not in the paper: without it
/// every chair leg and scan speck adds a loop, junctions and spurious minima to the Voronoi graph.
/// 0.5 m² keeps walls, pillars and table blocks (ipa furnished maps) and drops legs and specks.
pub const MAX_ISLAND_AREA_M2: f64 = 0.5;
/// Only cells at least this far from an obstacle (m) are passable: the skeleton covers only them
/// (no branches into the cracks of scanned walls), segments connect only through them (a slit
/// between two wall blocks does not join two rooms), and critical points have at least this
/// clearance. 0.15 m: passages narrower than 0.3 m are no passages for a robot.
pub const MIN_PASSAGE_CLEARANCE_M: f64 = 0.15;
/// Nearest obstacles of neighbouring cells at least this far apart make a medial-axis anchor (m):
/// the finest passage that gets its own skeleton branch is about this wide.
pub const ANCHOR_MIN_SEPARATION_M: f64 = 0.3;
/// ... and at least this multiple of the clearance apart: 2 between facing walls, √2 on the
/// bisector of a right-angled corner; 1.6 keeps the first and drops the second (corner spurs).
pub const ANCHOR_SEPARATION_RATIO: f64 = 1.6;
/// A spur (end cell to junction) is pruned if shorter than this multiple of the junction's
/// clearance plus [`SPUR_MIN_LENGTH_M`] (a corner branch is about √2 × the clearance long) ...
pub const SPUR_LENGTH_FACTOR: f64 = 1.5;
/// ... see [`SPUR_LENGTH_FACTOR`] (m).
pub const SPUR_MIN_LENGTH_M: f64 = 0.3;
/// ... unless, walking from the junction, its clearance rises after a minimum by at least this
/// much (m) ...
pub const SPUR_RISE_M: f64 = 0.15;
/// ... and this fraction of the minimum: a door into a small room.
pub const SPUR_RISE_RATIO: f64 = 0.3;
/// A clearance minimum must be the lowest clearance along the skeleton within this multiple of its
/// clearance (plus [`LOCAL_MIN_WINDOW_MIN_M`]) on either side. The ipa Voronoi segmentation grows
/// its neighbourhood along the graph similarly.
pub const LOCAL_MIN_WINDOW_FACTOR: f64 = 2.0;
/// See [`LOCAL_MIN_WINDOW_FACTOR`] (m).
pub const LOCAL_MIN_WINDOW_MIN_M: f64 = 0.5;
/// Significance: within this multiple of the clearance (plus [`DEPTH_WINDOW_MIN_M`]) on both sides
/// the clearance must rise to [`DEPTH_RATIO`] × the minimum and by [`DEPTH_MIN_M`].
pub const DEPTH_WINDOW_FACTOR: f64 = 3.0;
/// See [`DEPTH_WINDOW_FACTOR`] (m).
pub const DEPTH_WINDOW_MIN_M: f64 = 1.0;
/// See [`DEPTH_WINDOW_FACTOR`].
pub const DEPTH_RATIO: f64 = 1.3;
/// See [`DEPTH_WINDOW_FACTOR`] (m).
pub const DEPTH_MIN_M: f64 = 0.1;
/// Critical points have at most this clearance (m): an opening up to 4 m wide can be a doorway
/// (the ipa office and Freiburg maps have openings of 2.5–3.5 m between rooms), wider ones are not.
pub const MAX_CRITICAL_CLEARANCE_M: f64 = 2.0;
/// Junction hops: 2 in Holz et al. 2010 ("adjacent to a junction node or adjacent to another node
/// that is adjacent to a junction node"); 1 is the rule of Wurm et al. 2008.
pub const MAX_JUNCTION_HOPS: u32 = 2;
/// Of two critical points closer than this multiple of the larger clearance only the narrower one
/// stays (the ipa Voronoi segmentation uses a factor too, `min_critical_point_distance_factor`).
pub const MIN_CRITICAL_SPACING_FACTOR: f64 = 1.5;
/// Drop critical points whose two sides stay connected round their critical line (not in the
/// paper, whose merge rule keeps such a point's two segments apart): a single cut of a loop round
/// a table then no longer splits the room, but two rooms joined through a second passage without
/// a critical point become one. Off by default; on the ipa maps it makes no difference on average.
pub const DROP_NON_SEPARATING_POINTS: bool = false;
/// Segments below this area join a neighbour (m²). The ipa evaluation ignores segments of at most
/// 100 px (0.25 m² at 0.05 m); a room smaller than 1 m² is not worth a goal of its own.
pub const MIN_SEGMENT_AREA_M2: f64 = 1.0;
/// Spur pruning repeats at most this often.
pub const MAX_PRUNE_ROUNDS: u32 = 10;

/// Parameters of [`segment`]; lengths in metres, areas in m². Defaults: the named constants of this
/// module.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentationParams {
    /// [`MAX_ISLAND_AREA_M2`]
    pub max_island_area_m2: f64,
    /// [`MIN_PASSAGE_CLEARANCE_M`]
    pub min_passage_clearance_m: f64,
    /// [`ANCHOR_MIN_SEPARATION_M`]
    pub anchor_min_separation_m: f64,
    /// [`ANCHOR_SEPARATION_RATIO`]
    pub anchor_separation_ratio: f64,
    /// [`SPUR_LENGTH_FACTOR`]
    pub spur_length_factor: f64,
    /// [`SPUR_MIN_LENGTH_M`]
    pub spur_min_length_m: f64,
    /// [`SPUR_RISE_M`]
    pub spur_rise_m: f64,
    /// [`SPUR_RISE_RATIO`]
    pub spur_rise_ratio: f64,
    /// [`MAX_PRUNE_ROUNDS`]
    pub max_prune_rounds: u32,
    /// [`LOCAL_MIN_WINDOW_FACTOR`]
    pub local_min_window_factor: f64,
    /// [`LOCAL_MIN_WINDOW_MIN_M`]
    pub local_min_window_min_m: f64,
    /// [`DEPTH_WINDOW_FACTOR`]
    pub depth_window_factor: f64,
    /// [`DEPTH_WINDOW_MIN_M`]
    pub depth_window_min_m: f64,
    /// [`DEPTH_RATIO`]
    pub depth_ratio: f64,
    /// [`DEPTH_MIN_M`]
    pub depth_min_m: f64,
    /// [`MAX_CRITICAL_CLEARANCE_M`]
    pub max_critical_clearance_m: f64,
    /// [`MAX_JUNCTION_HOPS`]
    pub max_junction_hops: u32,
    /// [`MIN_CRITICAL_SPACING_FACTOR`]
    pub min_critical_spacing_factor: f64,
    /// [`DROP_NON_SEPARATING_POINTS`]
    pub drop_non_separating_points: bool,
    /// [`MIN_SEGMENT_AREA_M2`]
    pub min_segment_area_m2: f64,
}

impl Default for SegmentationParams {
    fn default() -> Self {
        Self {
            max_island_area_m2: MAX_ISLAND_AREA_M2,
            min_passage_clearance_m: MIN_PASSAGE_CLEARANCE_M,
            anchor_min_separation_m: ANCHOR_MIN_SEPARATION_M,
            anchor_separation_ratio: ANCHOR_SEPARATION_RATIO,
            spur_length_factor: SPUR_LENGTH_FACTOR,
            spur_min_length_m: SPUR_MIN_LENGTH_M,
            spur_rise_m: SPUR_RISE_M,
            spur_rise_ratio: SPUR_RISE_RATIO,
            max_prune_rounds: MAX_PRUNE_ROUNDS,
            local_min_window_factor: LOCAL_MIN_WINDOW_FACTOR,
            local_min_window_min_m: LOCAL_MIN_WINDOW_MIN_M,
            depth_window_factor: DEPTH_WINDOW_FACTOR,
            depth_window_min_m: DEPTH_WINDOW_MIN_M,
            depth_ratio: DEPTH_RATIO,
            depth_min_m: DEPTH_MIN_M,
            max_critical_clearance_m: MAX_CRITICAL_CLEARANCE_M,
            max_junction_hops: MAX_JUNCTION_HOPS,
            min_critical_spacing_factor: MIN_CRITICAL_SPACING_FACTOR,
            drop_non_separating_points: DROP_NON_SEPARATING_POINTS,
            min_segment_area_m2: MIN_SEGMENT_AREA_M2,
        }
    }
}

/// Why a segmentation could not be scored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SegmentationError {
    #[error("ground truth is {gt_width} x {gt_height} pixels but the map is {map_width} x {map_height}")]
    SizeMismatch { map_width: usize, map_height: usize, gt_width: usize, gt_height: usize },
    #[error("{labels} labels for a {width} x {height} grid")]
    LabelCount { labels: usize, width: usize, height: usize },
}

/// The Voronoi diagram of the free space as a pixel graph: its cells, each with its degree (number
/// of 8-neighbours on the skeleton: 1 end, 2 chain, ≥ 3 junction) and clearance (distance from
/// the cell centre to the nearest obstacle cell centre).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct VoronoiGraph {
    /// Flat indices (`y · width + x`) of the skeleton cells, ascending.
    pub cells: Vec<u32>,
    /// Degree of each entry of `cells`.
    pub degree: Vec<u8>,
    /// Clearance of each entry of `cells`, metres.
    pub clearance_m: Vec<f32>,
}

/// A segmentation of a grid's free space.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Segmentation {
    pub width: usize,
    pub height: usize,
    /// Per cell (grid order): 0 = not free, else the segment `1..=segment_count`. Labels are
    /// numbered in order of their first cell.
    pub labels: Vec<u32>,
    pub segment_count: u32,
    /// Flat indices of the Voronoi skeleton cells, ascending (= `graph.cells`). A skeleton cell
    /// may lie on an ignored obstacle island.
    pub skeleton: Vec<u32>,
    /// Flat indices of the critical points, ascending (skeleton cells of degree 2).
    pub critical_points: Vec<u32>,
    /// Per critical point, the two obstacle cells its critical line joins through it (flat indices,
    /// clamped into the grid).
    pub critical_lines: Vec<[u32; 2]>,
    /// Per critical point, its clearance in metres (half the width of the passage).
    pub critical_clearance_m: Vec<f32>,
    /// The Voronoi diagram with degrees and clearances.
    pub graph: VoronoiGraph,
}

/// Segments the free space `free` (grid order, `width × height`, cells of `resolution_m`) into
/// rooms (see the module docs). Cells beyond `free.len()` count as not free.
///
/// # Panics
/// If `resolution_m` is not positive and finite, or the bounding box of the free cells (plus a
/// border) has more than `u32::MAX` cells.
pub fn segment(
    free: &[bool],
    width: usize,
    height: usize,
    resolution_m: f64,
    params: &SegmentationParams,
) -> Segmentation {
    assert!(resolution_m.is_finite() && resolution_m > 0.0, "resolution {resolution_m} m");
    let n = width.checked_mul(height).expect("grid size overflows usize");
    let is_free = |i: usize| i < free.len() && free[i];
    let mut out = Segmentation { width, height, labels: vec![0; n], ..Default::default() };
    // Bounding box of the free cells.
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..height {
        let row = y * width;
        let mut any = false;
        for x in 0..width {
            if is_free(row + x) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                any = true;
            }
        }
        if any {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 == usize::MAX {
        return out;
    }
    // Work grid: the box plus a one-cell obstacle border. Work (wx, wy) = grid (x0 - 1 + wx, ...).
    let (ww, wh) = (x1 - x0 + 3, y1 - y0 + 3);
    assert!(ww * wh <= u32::MAX as usize, "{ww} x {wh} cells do not fit u32 indices");
    let to_grid = |wi: usize| -> usize {
        let (wx, wy) = (wi % ww, wi / ww);
        let gx = (x0 + wx).saturating_sub(1).min(width - 1);
        let gy = (y0 + wy).saturating_sub(1).min(height - 1);
        gy * width + gx
    };
    let mut work_free = vec![false; ww * wh];
    let mut free_cells: Vec<u32> = Vec::new();
    for wy in 1..wh - 1 {
        let gy = y0 + wy - 1;
        for wx in 1..ww - 1 {
            if is_free(gy * width + x0 + wx - 1) {
                work_free[wy * ww + wx] = true;
                free_cells.push((wy * ww + wx) as u32);
            }
        }
    }
    let cells = |m: f64| m / resolution_m;
    let island_cells = (params.max_island_area_m2 / (resolution_m * resolution_m)).max(0.0) as usize;
    let (filled, island) = fill_islands(&work_free, ww, wh, island_cells);
    let filled_cells = merge_sorted(&free_cells, &island);
    let ft = feature_transform::feature_transform(ww, wh, &filled);
    // Cells with the minimum passage clearance (islands ignored): the skeleton's domain.
    let min_sq = cells(params.min_passage_clearance_m).powi(2);
    let mut skeleton_free = filled.clone();
    let mut skeleton_cells_in: Vec<u32> = Vec::with_capacity(filled_cells.len());
    for &i in &filled_cells {
        if f64::from(ft.sq_dist[i as usize]) >= min_sq {
            skeleton_cells_in.push(i);
        } else {
            skeleton_free[i as usize] = false;
        }
    }

    let skeleton_params = skeleton::SkeletonParams {
        anchor_min_separation_cells: cells(params.anchor_min_separation_m),
        anchor_separation_ratio: params.anchor_separation_ratio,
        spur_length_factor: params.spur_length_factor,
        spur_min_length_cells: cells(params.spur_min_length_m),
        spur_rise_cells: cells(params.spur_rise_m),
        spur_rise_ratio: params.spur_rise_ratio,
        max_prune_rounds: params.max_prune_rounds as usize,
    };
    let (on, skeleton_cells) = skeleton::skeletonize(
        &skeleton_free,
        &skeleton_cells_in,
        ww,
        &ft.site,
        &ft.sq_dist,
        &skeleton_params,
    );
    let critical_params = critical::CriticalParams {
        local_min_window_factor: params.local_min_window_factor,
        local_min_window_min_cells: cells(params.local_min_window_min_m),
        depth_window_factor: params.depth_window_factor,
        depth_window_min_cells: cells(params.depth_window_min_m),
        depth_ratio: params.depth_ratio,
        depth_min_cells: cells(params.depth_min_m),
        min_clearance_cells: cells(params.min_passage_clearance_m),
        max_clearance_cells: cells(params.max_critical_clearance_m),
        max_junction_hops: params.max_junction_hops,
        min_spacing_factor: params.min_critical_spacing_factor,
    };
    let deg = critical::degrees(&on, &skeleton_cells, ww);
    let mut points =
        critical::critical_points(&on, &skeleton_cells, &deg, &filled, ww, &ft, &critical_params);
    // Passable: free (not an ignored island) and with the minimum clearance.
    let passable: Vec<bool> = skeleton_free.iter().zip(&work_free).map(|(&a, &b)| a && b).collect();
    let keep = if params.drop_non_separating_points {
        regions::separating(&passable, &free_cells, ww, &points)
    } else {
        vec![true; points.len()]
    };
    let mut k = 0;
    points.retain(|_| {
        k += 1;
        keep[k - 1]
    });
    let min_segment_cells =
        (params.min_segment_area_m2 / (resolution_m * resolution_m)).max(0.0).ceil() as usize;
    let work_labels =
        regions::segment_regions(&work_free, &passable, &free_cells, ww, &points, min_segment_cells);

    // Back to the grid, labels numbered by first cell.
    let mut compact: Vec<u32> = Vec::new();
    let mut count = 0u32;
    for &wi in &free_cells {
        let l = work_labels[wi as usize];
        if l == u32::MAX {
            continue;
        }
        if compact.len() <= l as usize {
            compact.resize(l as usize + 1, 0);
        }
        if compact[l as usize] == 0 {
            count += 1;
            compact[l as usize] = count;
        }
        out.labels[to_grid(wi as usize)] = compact[l as usize];
    }
    let mut graph = VoronoiGraph::default();
    for &wi in &skeleton_cells {
        let wi = wi as usize;
        graph.cells.push(to_grid(wi) as u32);
        graph.degree.push(deg[wi]);
        graph.clearance_m.push(((ft.sq_dist[wi] as f64).sqrt() * resolution_m) as f32);
    }
    out.segment_count = count;
    out.skeleton = graph.cells.clone();
    out.graph = graph;
    for p in &points {
        out.critical_points.push(to_grid(p.cell as usize) as u32);
        out.critical_lines
            .push([to_grid(p.line_ends[0] as usize) as u32, to_grid(p.line_ends[1] as usize) as u32]);
        out.critical_clearance_m.push((p.clearance_cells * resolution_m) as f32);
    }
    out
}

/// The union of two ascending, disjoint lists, ascending.
pub(crate) fn merge_sorted(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

/// `free` with every 8-connected obstacle component of at most `max_cells` cells that does not
/// touch the grid border made free, and the cells so made free (ascending). Components are labelled over
/// horizontal runs of obstacle cells with a union-find (runs of neighbouring rows touching at least
/// diagonally are joined).
fn fill_islands(free: &[bool], width: usize, height: usize, max_cells: usize) -> (Vec<bool>, Vec<u32>) {
    let mut out = free.to_vec();
    let mut filled = Vec::new();
    if max_cells == 0 {
        return (out, filled);
    }
    // Runs (x0, x1 inclusive) per row; row_start[y] is the first run of row y.
    let mut runs: Vec<(u32, u32)> = Vec::new();
    let mut row_start = Vec::with_capacity(height + 1);
    for y in 0..height {
        row_start.push(runs.len());
        let row = &free[y * width..(y + 1) * width];
        let mut x = 0;
        while x < width {
            if row[x] {
                x += 1;
                continue;
            }
            let x0 = x;
            while x < width && !row[x] {
                x += 1;
            }
            runs.push((x0 as u32, x as u32 - 1));
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let p = parent[a as usize];
            parent[a as usize] = parent[p as usize];
            a = p;
        }
        a
    }
    for y in 1..height {
        let (below, here) = (row_start[y - 1]..row_start[y], row_start[y]..row_start[y + 1]);
        let mut j = below.start;
        for i in here {
            let (a0, a1) = runs[i];
            // Skip runs of the row below that end left of this run's diagonal reach.
            while j < below.end && runs[j].1 + 1 < a0 {
                j += 1;
            }
            let mut k = j;
            while k < below.end && runs[k].0 <= a1 + 1 {
                let (ra, rb) = (find(&mut parent, i as u32), find(&mut parent, k as u32));
                if ra != rb {
                    parent[ra.max(rb) as usize] = ra.min(rb);
                }
                k += 1;
            }
        }
    }
    let mut size = vec![0usize; runs.len()];
    let mut border = vec![false; runs.len()];
    let mut root = vec![0u32; runs.len()];
    for y in 0..height {
        for i in row_start[y]..row_start[y + 1] {
            let r = find(&mut parent, i as u32);
            root[i] = r;
            let (x0, x1) = runs[i];
            size[r as usize] += (x1 - x0 + 1) as usize;
            if y == 0 || y + 1 == height || x0 == 0 || x1 as usize + 1 == width {
                border[r as usize] = true;
            }
        }
    }
    for y in 0..height {
        for i in row_start[y]..row_start[y + 1] {
            let r = root[i] as usize;
            if !border[r] && size[r] <= max_cells {
                let (x0, x1) = runs[i];
                let (a, b) = (y * width + x0 as usize, y * width + x1 as usize);
                out[a..=b].fill(true);
                filled.extend(a as u32..=b as u32);
            }
        }
    }
    (out, filled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Brute force: flood every 8-connected obstacle component, fill it if it is small and off the
    /// border.
    fn fill_islands_brute(free: &[bool], w: usize, h: usize, max_cells: usize) -> Vec<bool> {
        let mut out = free.to_vec();
        let mut seen = vec![false; free.len()];
        for s in 0..free.len() {
            if free[s] || seen[s] {
                continue;
            }
            let (mut stack, mut comp) = (vec![s], Vec::new());
            seen[s] = true;
            while let Some(i) = stack.pop() {
                comp.push(i);
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                for (dx, dy) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                        let q = ny as usize * w + nx as usize;
                        if !free[q] && !seen[q] {
                            seen[q] = true;
                            stack.push(q);
                        }
                    }
                }
            }
            let border = comp.iter().any(|&i| i % w == 0 || i / w == 0 || i % w == w - 1 || i / w == h - 1);
            if !border && comp.len() <= max_cells {
                comp.iter().for_each(|&i| out[i] = true);
            }
        }
        out
    }

    #[test]
    fn island_filling_matches_a_flood_fill() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for &(w, h) in &[(1, 1), (5, 4), (17, 11), (40, 30)] {
            for density in [0.05, 0.2, 0.45, 0.7] {
                for max_cells in [0, 1, 3, 10, 50] {
                    let free: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
                    let (out, added) = fill_islands(&free, w, h, max_cells);
                    assert_eq!(out, fill_islands_brute(&free, w, h, max_cells), "{w}x{h} max {max_cells}");
                    let expected: Vec<u32> =
                        (0..w * h).filter(|&i| out[i] && !free[i]).map(|i| i as u32).collect();
                    let mut added = added;
                    added.sort_unstable();
                    assert_eq!(added, expected);
                }
            }
        }
    }

    #[test]
    fn params_round_trip_through_serde_with_defaults() {
        let p = SegmentationParams::default();
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<SegmentationParams>(&text).unwrap(), p);
        let partial: SegmentationParams = serde_json::from_str(r#"{"max_junction_hops": 1}"#).unwrap();
        assert_eq!(partial.max_junction_hops, 1);
        assert_eq!(partial.depth_ratio, DEPTH_RATIO);
        assert!(serde_json::from_str::<SegmentationParams>(r#"{"no_such_key": 1}"#).is_err());
    }
}
