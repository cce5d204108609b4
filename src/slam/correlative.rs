//! A correlative scan matcher for loop-closure candidates far from the current estimate.
//!
//! The reference points become a likelihood grid (Olson, "Real-time correlative scan matching",
//! ICRA 2009): each cell holds `exp(−d²/2σ²)` of the distance `d` from its centre to the nearest
//! reference point, zero beyond `cutoff_sigmas·σ`. A scan's score at a pose is the mean
//! likelihood of its points. The search is exhaustive over rotations, at the angular step of
//! Hess, Kohler, Rapp and Andor, "Real-time loop closure in 2D LIDAR SLAM" (ICRA 2016, eq. 7:
//! `δθ = arccos(1 − r²/2d²)` for resolution `r` and the scan's farthest point `d`), and
//! branch-and-bound over integer-cell translations (ibid., sec. V-C), whose bounds come from
//! precomputed grids: level `k` holds the maximum of the likelihood over the `2^k × 2^k` cells
//! starting at each cell, so a level-`k` score bounds every translation of its block.
//!
//! A second branch-and-bound pass finds the best pose farther than the ambiguity distance or
//! angle from the best one: its score, close to the best's, flags aliasing (two look-alike
//! places). The best pose is finally refined below the cell size by parabolic interpolation of
//! the bilinearly interpolated score, one axis at a time. Ties go to the lowest candidate index
//! (rotation, then x, then y offset); everything is deterministic.

use crate::geometry::{Pose2, WorldPoint};

/// Cell size of the likelihood grid: the map's minimum point distance (5 cm), so reference points
/// along a wall leave no gaps between cells.
pub const CORRELATIVE_RESOLUTION_DEFAULT_M: f64 = 0.05;
/// Width of the likelihood's Gaussian falloff: the cell size, about the LMS 200's 1 cm noise plus
/// the half-cell quantisation of the grid and of the reference points (Olson 2009 uses the
/// sensor noise inflated by the map's discretisation).
pub const CORRELATIVE_SIGMA_DEFAULT_M: f64 = 0.05;
/// Beyond this many σ the likelihood is cut to zero (`exp(−4.5)` = 1 % at 3σ).
pub const CORRELATIVE_CUTOFF_SIGMAS_DEFAULT: f64 = 3.0;
/// Precomputed levels, the finest included: the coarsest covers 64 cells (3.2 m at 5 cm), so a
/// ±1 m window needs one top candidate per rotation. Cartographer's default
/// `branch_and_bound_depth` is 7 as well.
pub const CORRELATIVE_LEVELS_DEFAULT: u32 = 7;
/// A match scoring less than this (mean likelihood) is no match. Zero: the caller gates on the
/// score and on its ambiguity.
pub const CORRELATIVE_MIN_SCORE_DEFAULT: f64 = 0.0;
/// A pose this far from the best (in translation) counts as a different place for
/// `second_best_score`: far beyond the σ of the likelihood, within the ±1 m loop-closure windows.
pub const CORRELATIVE_AMBIGUITY_DISTANCE_DEFAULT_M: f64 = 0.5;
/// ... or this far in heading.
pub const CORRELATIVE_AMBIGUITY_ANGLE_DEFAULT_DEG: f64 = 10.0;
/// At most this many cells over all levels (4 bytes each: 256 MB): a guard against a reference
/// set spread over an absurd extent.
pub const CORRELATIVE_MAX_GRID_CELLS: usize = 1 << 26;

/// Most rotations or translation steps per axis searched: a guard against absurd windows.
const MAX_STEPS_PER_AXIS: f64 = 20_000.0;
/// Rounds of sub-cell refinement.
const REFINEMENT_ROUNDS: u32 = 2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelativeConfig {
    pub resolution_m: f64,
    pub sigma_m: f64,
    pub cutoff_sigmas: f64,
    pub levels: u32,
    pub min_score: f64,
    pub ambiguity_distance_m: f64,
    pub ambiguity_angle_rad: f64,
}

impl Default for CorrelativeConfig {
    fn default() -> Self {
        Self {
            resolution_m: CORRELATIVE_RESOLUTION_DEFAULT_M,
            sigma_m: CORRELATIVE_SIGMA_DEFAULT_M,
            cutoff_sigmas: CORRELATIVE_CUTOFF_SIGMAS_DEFAULT,
            levels: CORRELATIVE_LEVELS_DEFAULT,
            min_score: CORRELATIVE_MIN_SCORE_DEFAULT,
            ambiguity_distance_m: CORRELATIVE_AMBIGUITY_DISTANCE_DEFAULT_M,
            ambiguity_angle_rad: CORRELATIVE_AMBIGUITY_ANGLE_DEFAULT_DEG.to_radians(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CorrelativeError {
    #[error("the reference set has no finite point")]
    NoReferencePoints,
    #[error("invalid correlative matcher configuration: {0}")]
    InvalidConfig(&'static str),
    #[error("the likelihood grid would need {cells} cells (at most {CORRELATIVE_MAX_GRID_CELLS})")]
    GridTooLarge { cells: usize },
}

/// The search window around the guess: translations within `±half_x_m`, `±half_y_m` (map
/// frame) and headings within `±half_theta_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchWindow {
    pub half_x_m: f64,
    pub half_y_m: f64,
    pub half_theta_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelativeMatch {
    pub pose_in_map: Pose2,
    /// Mean likelihood of the scan's points at the best grid pose, `0..=1`.
    pub score: f64,
    /// The best score of a pose farther than the ambiguity distance or angle from the best (0
    /// if the window holds none): close to `score` means ambiguous.
    pub second_best_score: f64,
    /// Candidate scores computed, at all levels of both searches.
    pub evaluated_candidates: u64,
}

/// The likelihood grid of a reference point set (map frame) and its max-pooled levels.
#[derive(Debug, Clone)]
pub struct CorrelativeGrid {
    origin_x_m: f64,
    origin_y_m: f64,
    resolution_m: f64,
    width: usize,
    height: usize,
    /// Level k: per cell, the maximum likelihood over the 2^k × 2^k cells starting at it.
    levels: Vec<Vec<f32>>,
}

impl CorrelativeGrid {
    /// Precomputes the grid of `reference_in_map` (non-finite points are skipped).
    pub fn new(
        reference_in_map: &[WorldPoint],
        config: &CorrelativeConfig,
    ) -> Result<Self, CorrelativeError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(config.resolution_m) {
            return Err(CorrelativeError::InvalidConfig("resolution_m must be positive"));
        }
        if !positive(config.sigma_m) || !positive(config.cutoff_sigmas) {
            return Err(CorrelativeError::InvalidConfig("sigma_m and cutoff_sigmas must be positive"));
        }
        if !(1..=12).contains(&config.levels) {
            return Err(CorrelativeError::InvalidConfig("levels must be within 1..=12"));
        }
        let points: Vec<WorldPoint> = reference_in_map.iter().copied().filter(|p| p.is_finite()).collect();
        let Some(first) = points.first() else { return Err(CorrelativeError::NoReferencePoints) };
        let (mut min, mut max) = (*first, *first);
        for p in &points {
            min = WorldPoint::new(min.x_m.min(p.x_m), min.y_m.min(p.y_m));
            max = WorldPoint::new(max.x_m.max(p.x_m), max.y_m.max(p.y_m));
        }
        let res = config.resolution_m;
        let cutoff_m = config.sigma_m * config.cutoff_sigmas;
        // The margin holds the falloff, and lets a coarse block that starts left of the reference
        // cells see them (a block starting farther out covers only zeros).
        let margin = (1usize << (config.levels - 1)) + (cutoff_m / res).ceil() as usize + 1;
        let cells_along = |extent_m: f64| (extent_m / res).ceil() + 1.0 + 2.0 * margin as f64;
        let (w, h) = (cells_along(max.x_m - min.x_m), cells_along(max.y_m - min.y_m));
        let total = w * h * f64::from(config.levels);
        if total.is_nan() || total > CORRELATIVE_MAX_GRID_CELLS as f64 {
            return Err(CorrelativeError::GridTooLarge { cells: total.min(usize::MAX as f64) as usize });
        }
        let (width, height) = (w as usize, h as usize);
        let origin_x_m = min.x_m - margin as f64 * res;
        let origin_y_m = min.y_m - margin as f64 * res;
        let mut base = vec![0.0f32; width * height];
        let reach = (cutoff_m / res).ceil() as i64;
        let (cut2, two_sigma2) = (cutoff_m * cutoff_m, 2.0 * config.sigma_m * config.sigma_m);
        for p in &points {
            let cx = ((p.x_m - origin_x_m) / res).floor() as i64;
            let cy = ((p.y_m - origin_y_m) / res).floor() as i64;
            // The margin keeps every stamped cell inside the grid.
            for iy in cy - reach..=cy + reach {
                let dy = origin_y_m + (iy as f64 + 0.5) * res - p.y_m;
                for ix in cx - reach..=cx + reach {
                    let dx = origin_x_m + (ix as f64 + 0.5) * res - p.x_m;
                    let d2 = dx * dx + dy * dy;
                    if d2 <= cut2 {
                        let cell = &mut base[iy as usize * width + ix as usize];
                        *cell = cell.max((-d2 / two_sigma2).exp() as f32);
                    }
                }
            }
        }
        let mut levels = vec![base];
        for k in 1..config.levels as usize {
            let half = 1usize << (k - 1);
            let prev = &levels[k - 1];
            let at = |x: usize, y: usize| if x < width && y < height { prev[y * width + x] } else { 0.0 };
            let mut next = vec![0.0f32; width * height];
            for y in 0..height {
                for x in 0..width {
                    next[y * width + x] =
                        at(x, y).max(at(x + half, y)).max(at(x, y + half)).max(at(x + half, y + half));
                }
            }
            levels.push(next);
        }
        Ok(Self { origin_x_m, origin_y_m, resolution_m: res, width, height, levels })
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    #[inline]
    fn value(&self, level: usize, ix: i64, iy: i64) -> f32 {
        if ix < 0 || iy < 0 || ix >= self.width as i64 || iy >= self.height as i64 {
            return 0.0;
        }
        self.levels[level][iy as usize * self.width + ix as usize]
    }

    /// The likelihood at `p`, bilinear between cell centres.
    fn interpolated(&self, p: WorldPoint) -> f64 {
        let fx = (p.x_m - self.origin_x_m) / self.resolution_m - 0.5;
        let fy = (p.y_m - self.origin_y_m) / self.resolution_m - 0.5;
        if !(fx.abs() < 1e9 && fy.abs() < 1e9) {
            return 0.0;
        }
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let v = |x, y| f64::from(self.value(0, x, y));
        (1.0 - ty) * ((1.0 - tx) * v(x0, y0) + tx * v(x0 + 1, y0))
            + ty * ((1.0 - tx) * v(x0, y0 + 1) + tx * v(x0 + 1, y0 + 1))
    }

    /// Mean interpolated likelihood of `scan_in_robot` at `pose`.
    fn score_at(&self, scan_in_robot: &[WorldPoint], pose: Pose2) -> f64 {
        let sum: f64 = scan_in_robot.iter().map(|p| self.interpolated(pose.transform_point(*p))).sum();
        sum / scan_in_robot.len() as f64
    }
}

/// A candidate block of translations at one rotation: offsets `x..x+2^level`, `y..y+2^level`
/// cells from the guess.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    rotation: usize,
    x: i64,
    y: i64,
    level: usize,
    score: f64,
}

impl Candidate {
    fn key(&self) -> (usize, i64, i64) {
        (self.rotation, self.x, self.y)
    }
}

#[derive(Debug, Clone, Copy)]
struct Best {
    score: f64,
    key: Option<(usize, i64, i64)>,
}

impl Best {
    /// Whether a pose with `score` and `key` (or a block whose scores are at most `score` and
    /// keys at least `key`) may beat this one.
    fn beaten_by(&self, score: f64, key: (usize, i64, i64)) -> bool {
        match self.key {
            None => score >= self.score,
            Some(k) => score > self.score || (score == self.score && key < k),
        }
    }
}

/// The poses excluded from the second search: near the best one in both translation and heading.
struct Exclusion {
    best: (usize, i64, i64),
    rotations: usize,
    cells: f64,
}

struct Search<'a> {
    grid: &'a CorrelativeGrid,
    /// Per rotation, the cells of the scan's points at the guess's translation.
    cells: Vec<(i64, i64)>,
    point_count: usize,
    half_cells: (i64, i64),
    evaluated: u64,
}

impl Search<'_> {
    fn score(&mut self, rotation: usize, x: i64, y: i64, level: usize) -> f64 {
        self.evaluated += 1;
        let cells = &self.cells[rotation * self.point_count..(rotation + 1) * self.point_count];
        let sum: f64 = cells.iter().map(|&(cx, cy)| f64::from(self.grid.value(level, cx + x, cy + y))).sum();
        sum / self.point_count as f64
    }

    /// Whether every leaf of `c` is excluded.
    fn all_excluded(c: &Candidate, exclusion: Option<&Exclusion>) -> bool {
        let Some(e) = exclusion else { return false };
        if c.rotation.abs_diff(e.best.0) > e.rotations {
            return false;
        }
        let size = (1i64 << c.level) - 1;
        let far = |lo: i64, b: i64| (lo - b).abs().max((lo + size - b).abs()) as f64;
        far(c.x, e.best.1).hypot(far(c.y, e.best.2)) <= e.cells
    }

    fn excluded(key: (usize, i64, i64), exclusion: Option<&Exclusion>) -> bool {
        let Some(e) = exclusion else { return false };
        key.0.abs_diff(e.best.0) <= e.rotations
            && ((key.1 - e.best.1) as f64).hypot((key.2 - e.best.2) as f64) <= e.cells
    }

    fn descend(&mut self, c: Candidate, best: &mut Best, exclusion: Option<&Exclusion>) {
        if c.level == 0 {
            if !Self::excluded(c.key(), exclusion) && best.beaten_by(c.score, c.key()) {
                *best = Best { score: c.score, key: Some(c.key()) };
            }
            return;
        }
        let level = c.level - 1;
        let step = 1i64 << level;
        let mut children = Vec::with_capacity(4);
        for (dx, dy) in [(0, 0), (0, step), (step, 0), (step, step)] {
            let (x, y) = (c.x + dx, c.y + dy);
            if x > self.half_cells.0 || y > self.half_cells.1 {
                continue;
            }
            let score = self.score(c.rotation, x, y, level);
            children.push(Candidate { rotation: c.rotation, x, y, level, score });
        }
        sort_candidates(&mut children);
        for child in children {
            if !best.beaten_by(child.score, child.key()) {
                break;
            }
            if !Self::all_excluded(&child, exclusion) {
                self.descend(child, best, exclusion);
            }
        }
    }

    fn run(&mut self, top: &[Candidate], min_score: f64, exclusion: Option<&Exclusion>) -> Best {
        let mut best = Best { score: min_score, key: None };
        for c in top {
            if !best.beaten_by(c.score, c.key()) {
                break;
            }
            if !Self::all_excluded(c, exclusion) {
                self.descend(*c, &mut best, exclusion);
            }
        }
        best
    }
}

/// Highest score first, then the lowest index.
fn sort_candidates(candidates: &mut [Candidate]) {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.key().cmp(&b.key())));
}

/// Matches `scan_in_robot` against `reference` within `window` around `guess` (see the module
/// documentation). `None` for an empty scan, a non-finite guess, an invalid window, or no pose
/// reaching `config.min_score`.
pub fn match_scan(
    scan_in_robot: &[WorldPoint],
    reference: &CorrelativeGrid,
    guess: Pose2,
    window: SearchWindow,
    config: &CorrelativeConfig,
) -> Option<CorrelativeMatch> {
    let res = reference.resolution_m;
    let valid = |v: f64| v.is_finite() && v >= 0.0;
    if !guess.is_finite()
        || !valid(window.half_x_m)
        || !valid(window.half_y_m)
        || !valid(window.half_theta_rad)
    {
        return None;
    }
    let points: Vec<WorldPoint> = scan_in_robot.iter().copied().filter(|p| p.is_finite()).collect();
    if points.is_empty() {
        return None;
    }
    let max_range_m = points.iter().map(|p| p.x_m.hypot(p.y_m)).fold(0.0, f64::max).max(res);
    let angle_step_rad = (1.0 - res * res / (2.0 * max_range_m * max_range_m)).clamp(-1.0, 1.0).acos();
    let steps = |half: f64, step: f64| (half / step).ceil().min(MAX_STEPS_PER_AXIS) as i64;
    let half_rotations = steps(window.half_theta_rad, angle_step_rad);
    let half_cells = (steps(window.half_x_m, res), steps(window.half_y_m, res));
    let rotations = (2 * half_rotations + 1) as usize;
    let theta_of = |r: usize| guess.theta_rad + (r as i64 - half_rotations) as f64 * angle_step_rad;
    let mut cells = Vec::with_capacity(rotations * points.len());
    for r in 0..rotations {
        let pose = Pose2 { theta_rad: theta_of(r), ..guess };
        for p in &points {
            let q = pose.transform_point(*p);
            let cx = ((q.x_m - reference.origin_x_m) / res).floor().clamp(-1e12, 1e12) as i64;
            let cy = ((q.y_m - reference.origin_y_m) / res).floor().clamp(-1e12, 1e12) as i64;
            cells.push((cx, cy));
        }
    }
    let mut search = Search { grid: reference, cells, point_count: points.len(), half_cells, evaluated: 0 };
    let top_level = reference.levels.len() - 1;
    let top_step = 1usize << top_level;
    let mut top = Vec::new();
    for rotation in 0..rotations {
        for x in (-half_cells.0..=half_cells.0).step_by(top_step) {
            for y in (-half_cells.1..=half_cells.1).step_by(top_step) {
                let score = search.score(rotation, x, y, top_level);
                top.push(Candidate { rotation, x, y, level: top_level, score });
            }
        }
    }
    sort_candidates(&mut top);
    let best = search.run(&top, config.min_score, None);
    let key = best.key?;
    let exclusion = Exclusion {
        best: key,
        rotations: (config.ambiguity_angle_rad / angle_step_rad).floor().clamp(0.0, MAX_STEPS_PER_AXIS)
            as usize,
        cells: (config.ambiguity_distance_m / res).clamp(0.0, MAX_STEPS_PER_AXIS),
    };
    let second = search.run(&top, 0.0, Some(&exclusion));
    let pose = Pose2::new(guess.x_m + key.1 as f64 * res, guess.y_m + key.2 as f64 * res, theta_of(key.0));
    let pose_in_map = refine(reference, &points, pose, res * 0.5, angle_step_rad * 0.5);
    Some(CorrelativeMatch {
        pose_in_map: Pose2 {
            theta_rad: crate::geometry::normalize_angle_rad(pose_in_map.theta_rad),
            ..pose_in_map
        },
        score: best.score,
        second_best_score: if second.key.is_some() { second.score } else { 0.0 },
        evaluated_candidates: search.evaluated,
    })
}

/// Sub-cell refinement: per axis, the vertex of the parabola through the interpolated scores at
/// `−h, 0, +h`, kept within `±h` and only if it scores at least as well.
fn refine(grid: &CorrelativeGrid, points: &[WorldPoint], mut pose: Pose2, h_m: f64, h_rad: f64) -> Pose2 {
    let mut current = grid.score_at(points, pose);
    for _ in 0..REFINEMENT_ROUNDS {
        for axis in 0..3 {
            let h = if axis == 2 { h_rad } else { h_m };
            let shifted = |d: f64| match axis {
                0 => Pose2 { x_m: pose.x_m + d, ..pose },
                1 => Pose2 { y_m: pose.y_m + d, ..pose },
                _ => Pose2 { theta_rad: pose.theta_rad + d, ..pose },
            };
            let minus = grid.score_at(points, shifted(-h));
            let plus = grid.score_at(points, shifted(h));
            let curvature = minus - 2.0 * current + plus;
            if curvature < 0.0 {
                let d = (0.5 * (minus - plus) / curvature * h).clamp(-h, h);
                let candidate = shifted(d);
                let score = grid.score_at(points, candidate);
                if score >= current {
                    pose = candidate;
                    current = score;
                }
            }
        }
    }
    pose
}
