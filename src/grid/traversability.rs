//! The traversability map of Holz et al. 2010, sec. 2.2 (Fig. 3, step 1): a cell is traversable
//! if its reflection probability is at most `p_free` and its distance to the nearest obstacle cell
//! is at least `d_max`.

use super::obstacle_counts::ObstacleCounts;
use super::{CellBits, CellCounts, DistanceTransform, ReflectionGrid};
use serde::{Deserialize, Serialize};

/// The largest reflection probability of a traversable cell: `p_free = 0.25` in Holz et al. 2010,
/// sec. 2.2.
pub const P_FREE_DEFAULT: f32 = 0.25;

/// The smallest distance from a traversable cell to the closest obstacle: `d_max = 30 cm` in
/// Holz et al. 2010, sec. 2.2.
pub const D_MAX_DEFAULT_M: f64 = 0.30;

/// Slack subtracted from the squared clearance threshold (in cells²) before rounding it up to an
/// integer, so that a clearance that is an exact multiple of the resolution in decimal (0.30 m at
/// 0.05 m = 6 cells) is not lost to binary rounding.
const THRESHOLD_SLACK_SQ_CELLS: f64 = 1e-6;

/// Parameters of the traversability test (Holz et al. 2010, sec. 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraversabilityParams {
    /// Cells with a reflection probability above this are obstacles (if observed) and never
    /// traversable.
    pub p_free: f32,
    /// Minimum distance between the centre of a traversable cell and the centre of the nearest
    /// obstacle cell, in metres (the paper's `d_max`).
    pub clearance_m: f64,
}

impl Default for TraversabilityParams {
    fn default() -> Self {
        Self { p_free: P_FREE_DEFAULT, clearance_m: D_MAX_DEFAULT_M }
    }
}

/// Which cells are traversable, with the distance transform over obstacle cells that decided it.
///
/// Obstacle cells are the observed cells with `p > p_free`. Unknown cells are *not* obstacles for
/// the distance transform (otherwise no cell next to unknown space, i.e. no frontier, could ever
/// be traversable), but they are never traversable themselves.
///
/// Two ways to keep it: [`Self::compute`] recomputes everything from the grid;
/// [`Self::update`] changes only what the cells a grid's class journal noted
/// ([`ReflectionGrid::take_class_changes`]) can change, through per-cell counts of the obstacles
/// within `d_max`, and gives the same map bit for bit. After an update the distance transform
/// (for [`Self::clearance_m`]) is recomputed only when [`Self::refresh_clearance`] asks for it.
#[derive(Debug, Clone, Default)]
pub struct TraversabilityMap {
    distance_transform: DistanceTransform,
    /// Whether `distance_transform` and `window` describe the current map.
    distance_transform_fresh: bool,
    traversable: CellBits,
    resolution_m: f64,
    window: Window,
    grid_width: usize,
    p_free: f32,
    params: Option<TraversabilityParams>,
    /// The obstacles within `d_max` of every cell, for [`Self::update`] (`None` if the clearance
    /// is too large for them: then every update is a full computation).
    pub(super) obstacle_counts: Option<ObstacleCounts>,
}

impl TraversabilityMap {
    /// Recomputes the map for `grid`, reusing the buffers of the previous call. Only the box of
    /// observed cells ([`ReflectionGrid::observed_bounds`]) is computed: every obstacle lies in
    /// it, so distances inside it are exact, and every cell outside is unknown, so not traversable.
    pub fn compute(&mut self, grid: &ReflectionGrid, params: &TraversabilityParams) {
        let geometry = grid.geometry();
        let width = geometry.width as usize;
        self.resolution_m = geometry.resolution_m;
        self.grid_width = width;
        self.p_free = params.p_free;
        self.params = Some(*params);
        let counts = grid.counts();
        let p_free = params.p_free;
        let threshold_sq_cells = clearance_threshold_sq_cells(params.clearance_m, self.resolution_m);
        self.window = observed_window(grid);
        let window = self.window;
        // Cells outside the window must read false.
        self.traversable.reset(counts.len());
        self.rebuild_obstacle_counts(grid, threshold_sq_cells as u32);
        if self.obstacle_counts.is_some() {
            // Free with no obstacle within d_max: exactly what the distance transform decides,
            // without its buffer of 4 bytes per observed-box cell (the escape region asks for it
            // through `refresh_clearance`).
            self.release_distance_transform();
        }
        if let Self { obstacle_counts: Some(near), traversable, .. } = self {
            for wy in 0..window.height {
                let row = (window.y0 + wy) * width + window.x0;
                for (flat, c) in (row..).zip(counts.range(row..row + window.width)) {
                    traversable.set(flat, is_free(c, p_free) && near.is_clear(flat));
                }
            }
            return;
        }
        self.traversable_from_distance_transform(grid, threshold_sq_cells);
    }

    /// Traversability over the window from a distance transform of the observed box: the free
    /// cells with no obstacle cell closer than `threshold_sq_cells`.
    fn traversable_from_distance_transform(&mut self, grid: &ReflectionGrid, threshold_sq_cells: f32) {
        let (width, p_free) = (self.grid_width, self.p_free);
        let counts = grid.counts();
        self.compute_distance_transform(grid);
        let window = self.window;
        let distances = self.distance_transform.squared_distance_cells();
        for wy in 0..window.height {
            let row = (window.y0 + wy) * width + window.x0;
            let d_row = &distances[wy * window.width..(wy + 1) * window.width];
            for ((flat, c), &d_sq_cells) in (row..).zip(counts.range(row..row + window.width)).zip(d_row) {
                self.traversable.set(flat, is_free(c, p_free) && d_sq_cells >= threshold_sq_cells);
            }
        }
    }

    /// Frees the distance transform's buffer; [`Self::refresh_clearance`] computes it again.
    fn release_distance_transform(&mut self) {
        self.distance_transform = DistanceTransform::default();
        self.distance_transform_fresh = false;
    }

    /// The most changed cells [`Self::update`] follows on a grid of `cells` cells; past it, it
    /// computes the whole map. A class journal need list no more
    /// ([`ReflectionGrid::enable_class_journal`]).
    pub fn most_changes_updated(cells: usize) -> usize {
        cells / FULL_COMPUTE_DIVISOR
    }

    /// Brings the map up to date with `grid` after the cells in `changed` (and no others) changed
    /// since the last [`Self::compute`] or [`Self::update`] with the same grid size and `params`:
    /// the cells a [`ReflectionGrid::take_class_changes`] reported. Anything else (the first call,
    /// other parameters or grid size, or more changes than an update is worth) is a full
    /// [`Self::compute`]. Costs O(changes · disc) where obstacles appear or disappear.
    ///
    /// Returns `true` if it was a full computation; otherwise `traversable_changed` holds every
    /// cell whose traversability may have changed (and maybe others).
    pub fn update(
        &mut self,
        grid: &ReflectionGrid,
        params: &TraversabilityParams,
        changed: &[u32],
        traversable_changed: &mut Vec<u32>,
    ) -> bool {
        traversable_changed.clear();
        let geometry = grid.geometry();
        let (width, height) = (geometry.width as usize, geometry.height as usize);
        let threshold = clearance_threshold_sq_cells(params.clearance_m, geometry.resolution_m) as u32;
        let ready = self.params == Some(*params)
            && self.traversable.len() == grid.counts().len()
            && self.obstacle_counts.as_ref().is_some_and(|c| c.fits(width, height, threshold));
        if !ready || changed.len() > Self::most_changes_updated(grid.counts().len()) {
            self.compute(grid, params);
            return true;
        }
        // Stale from here on: its buffer is not kept for a later refresh.
        self.release_distance_transform();
        let p_free = params.p_free;
        let Self { traversable, obstacle_counts, .. } = self;
        let Some(obstacle_counts) = obstacle_counts.as_mut() else { return true };
        for &flat in changed {
            let flat = flat as usize;
            let Some(c) = grid.counts().get(flat) else { continue };
            let obstacle = is_obstacle(c, p_free);
            // A new obstacle makes its disc's cells unclear; a removed one clears some of them.
            obstacle_counts.set_obstacle(flat, obstacle, |n| {
                let now = !obstacle && is_free(grid.get(n), p_free);
                if traversable.get(n) != now {
                    traversable.set(n, now);
                    traversable_changed.push(n as u32);
                }
            });
            let now = is_free(c, p_free) && obstacle_counts.is_clear(flat);
            if traversable.get(flat) != now {
                traversable.set(flat, now);
                traversable_changed.push(flat as u32);
            }
        }
        false
    }

    /// Makes [`Self::clearance_m`] and [`Self::distance_transform`] describe the current map (a
    /// distance transform over the observed box), if no call since the last [`Self::compute`] or
    /// [`Self::update`] did; neither keeps one, since planning reads traversability only.
    pub fn refresh_clearance(&mut self, grid: &ReflectionGrid) {
        if !self.distance_transform_fresh {
            self.compute_distance_transform(grid);
        }
    }

    /// The distance transform over the observed box of `grid`, with the box as `window`.
    fn compute_distance_transform(&mut self, grid: &ReflectionGrid) {
        let width = grid.geometry().width as usize;
        let p_free = self.p_free;
        let counts = grid.counts();
        let window = observed_window(grid);
        self.window = window;
        let to_flat =
            |i: usize| (window.y0 + i / window.width.max(1)) * width + window.x0 + i % window.width.max(1);
        self.distance_transform
            .compute(window.width, window.height, |i| is_obstacle(counts.at(to_flat(i)), p_free));
        self.distance_transform_fresh = true;
    }

    /// Counts, from scratch, the obstacles within the clearance of every cell.
    fn rebuild_obstacle_counts(&mut self, grid: &ReflectionGrid, threshold_sq_cells: u32) {
        let geometry = grid.geometry();
        let (width, height) = (geometry.width as usize, geometry.height as usize);
        if !ObstacleCounts::supports(threshold_sq_cells) {
            self.obstacle_counts = None;
            return;
        }
        let mut counts = ObstacleCounts::new(width, height, threshold_sq_cells);
        let (window, p_free) = (self.window, self.p_free);
        for wy in 0..window.height {
            let row = (window.y0 + wy) * width + window.x0;
            for (i, c) in grid.counts().range(row..row + window.width).enumerate() {
                if is_obstacle(c, p_free) {
                    counts.set_obstacle(row + i, true, |_| {});
                }
            }
        }
        self.obstacle_counts = Some(counts);
    }

    /// Traversability of every cell, by flat index.
    pub fn traversable(&self) -> &CellBits {
        &self.traversable
    }

    /// Whether cell `flat` is traversable (`false` outside the grid).
    pub fn is_traversable(&self, flat: usize) -> bool {
        self.traversable.get(flat)
    }

    /// Distance in metres from the centre of cell `flat` to the centre of the nearest obstacle
    /// cell: `f64::INFINITY` if there is none or if `flat` lies outside the observed box (where
    /// every cell is unknown), 0 outside the grid. After an [`Self::update`], call
    /// [`Self::refresh_clearance`] first.
    pub fn clearance_m(&self, flat: usize) -> f64 {
        debug_assert!(self.distance_transform_fresh, "refresh_clearance after update");
        if flat >= self.traversable.len() {
            return 0.0;
        }
        self.window
            .local_index(flat, self.traversable.len(), self.grid_width())
            .and_then(|i| self.distance_transform.squared_distance_cells().get(i))
            .map_or(f64::INFINITY, |&d_sq_cells| f64::from(d_sq_cells).sqrt() * self.resolution_m)
    }

    /// The `p_free` of the last [`TraversabilityMap::compute`].
    pub fn p_free(&self) -> f32 {
        self.p_free
    }

    /// The box of cells the last [`TraversabilityMap::compute`] covered.
    pub fn window(&self) -> Window {
        self.window
    }

    /// The distance transform over obstacle cells from the last [`TraversabilityMap::compute`]
    /// or [`Self::refresh_clearance`], over [`Self::window`] (indexed `wy · window.width + wx`).
    pub fn distance_transform(&self) -> &DistanceTransform {
        &self.distance_transform
    }

    pub(super) fn grid_width(&self) -> usize {
        self.grid_width
    }
}

/// A box of cells: `x0..x0 + width` × `y0..y0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Window {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
}

impl Window {
    /// The index of grid cell `flat` inside the box, if it lies there.
    fn local_index(&self, flat: usize, len: usize, grid_width: usize) -> Option<usize> {
        if grid_width == 0 || flat >= len {
            return None;
        }
        let (x, y) = (flat % grid_width, flat / grid_width);
        (x >= self.x0 && y >= self.y0 && x < self.x0 + self.width && y < self.y0 + self.height)
            .then(|| (y - self.y0) * self.width + (x - self.x0))
    }
}

/// Above this fraction of the grid's cells changed, [`TraversabilityMap::update`] computes the
/// whole map instead (a rebase after a loop closure moves most of the map).
const FULL_COMPUTE_DIVISOR: usize = 8;

/// The box of every observed cell of `grid` ([`ReflectionGrid::observed_bounds`]), empty if none.
fn observed_window(grid: &ReflectionGrid) -> Window {
    grid.observed_bounds().map_or(Window::default(), |(x0, y0, x1, y1)| Window {
        x0,
        y0,
        width: x1 + 1 - x0,
        height: y1 + 1 - y0,
    })
}

/// An obstacle cell: observed, with a reflection probability above `p_free`.
#[inline]
fn is_obstacle(c: CellCounts, p_free: f32) -> bool {
    !c.is_unknown() && c.probability() > p_free
}

/// A free cell: observed, with a reflection probability of at most `p_free`.
#[inline]
fn is_free(c: CellCounts, p_free: f32) -> bool {
    !c.is_unknown() && c.probability() <= p_free
}

/// The smallest integer squared distance in cells² that satisfies `clearance_m`: squared distances
/// between cell centres are integers, so comparing against this is exact.
fn clearance_threshold_sq_cells(clearance_m: f64, resolution_m: f64) -> f32 {
    let clearance_cells = (clearance_m / resolution_m).max(0.0);
    (clearance_cells * clearance_cells - THRESHOLD_SLACK_SQ_CELLS).ceil().max(0.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::reflection::grid_from_picture;
    use crate::grid::{CellCounts, GridGeometry};

    /// Renders the traversable cells as a picture (top row first): `T` traversable, `-` not.
    fn picture_of(map: &TraversabilityMap, width: usize, height: usize) -> Vec<String> {
        (0..height)
            .rev()
            .map(|y| (0..width).map(|x| if map.is_traversable(y * width + x) { 'T' } else { '-' }).collect())
            .collect()
    }

    #[test]
    fn defaults_are_the_papers() {
        let p = TraversabilityParams::default();
        assert_eq!(p.p_free, 0.25);
        assert_eq!(p.clearance_m, 0.30);
    }

    #[test]
    fn threshold_is_exact_in_cells() {
        assert_eq!(clearance_threshold_sq_cells(0.30, 0.05), 36.0);
        assert_eq!(clearance_threshold_sq_cells(0.35, 0.05), 49.0);
        assert_eq!(clearance_threshold_sq_cells(0.29, 0.05), 34.0);
        assert_eq!(clearance_threshold_sq_cells(0.0, 0.05), 0.0);
        assert_eq!(clearance_threshold_sq_cells(-1.0, 0.05), 0.0);
        assert_eq!(clearance_threshold_sq_cells(1.5, 1.0), 3.0);
    }

    #[test]
    fn hand_drawn_map() {
        #[rustfmt::skip]
        let picture = [
            "??????????",
            "?........?",
            "?.######.?",
            "?........?",
            "?........?",
            "??????????",
        ];
        let grid = grid_from_picture(&picture, 1.0);
        let mut map = TraversabilityMap::default();
        // Clearance 1.5 cells: squared distance ≥ 3, i.e. not in the 8-neighbourhood of a wall.
        map.compute(&grid, &TraversabilityParams { p_free: 0.25, clearance_m: 1.5 });
        #[rustfmt::skip]
        let expected = [
            "----------",
            "----------",
            "----------",
            "----------",
            "-TTTTTTTT-",
            "----------",
        ];
        assert_eq!(picture_of(&map, 10, 6), expected);
        // The wall is at y = 3; cell (4, 1) is two rows below it.
        map.refresh_clearance(&grid);
        assert!((map.clearance_m(14) - 2.0).abs() < 1e-12);
        assert_eq!(map.clearance_m(3 * 10 + 4), 0.0);
        assert_eq!(map.clearance_m(1000), 0.0);
        assert!(!map.is_traversable(1000));

        // Zero clearance: every free cell is traversable, walls and unknown cells are not.
        map.compute(&grid, &TraversabilityParams { p_free: 0.25, clearance_m: 0.0 });
        #[rustfmt::skip]
        let expected = [
            "----------",
            "-TTTTTTTT-",
            "-T------T-",
            "-TTTTTTTT-",
            "-TTTTTTTT-",
            "----------",
        ];
        assert_eq!(picture_of(&map, 10, 6), expected);

        // Unknown cells stay untraversable even with a permissive p_free.
        map.compute(&grid, &TraversabilityParams { p_free: 0.6, clearance_m: 0.0 });
        assert!(!map.is_traversable(0));
    }

    #[test]
    fn p_free_boundary_and_exact_default_clearance() {
        // A single row at 0.05 m: obstacle at x = 0, free cells 1..=9 with p = 0.25 exactly.
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 10, 1);
        let mut grid = ReflectionGrid::new(geometry);
        grid.set(0, CellCounts { hits: 3, misses: 1 });
        for flat in 1..10 {
            grid.set(flat, CellCounts { hits: 1, misses: 3 });
        }
        let mut map = TraversabilityMap::default();
        map.compute(&grid, &TraversabilityParams::default());
        let t: Vec<bool> = map.traversable().to_bools();
        // Exactly 6 cells (0.30 m) from the obstacle is enough.
        assert_eq!(t, [false, false, false, false, false, false, true, true, true, true]);
        map.refresh_clearance(&grid);
        assert!((map.clearance_m(6) - 0.30).abs() < 1e-12);
        assert_eq!(map.window(), Window { x0: 0, y0: 0, width: 10, height: 1 });
        assert_eq!(map.distance_transform().squared_distance_cells()[6], 36.0);
    }
}

#[cfg(test)]
mod window_tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::{CellCounts, GridGeometry, brute_force_squared_distance};
    use rand::{Rng, SeedableRng};

    /// Computing only the observed box gives what the whole grid gives, also when the box grows
    /// and moves between calls.
    #[test]
    fn windowed_compute_equals_whole_grid() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 60, 45);
        let mut grid = ReflectionGrid::new(geometry);
        let mut map = TraversabilityMap::default();
        let params = TraversabilityParams { p_free: 0.25, clearance_m: 0.15 };
        for round in 0..6 {
            let (cx, cy) = (rng.random_range(5..55), rng.random_range(5..40));
            for _ in 0..300 {
                let x = (cx + rng.random_range(-8i32..=8)).clamp(0, 59) as usize;
                let y = (cy + rng.random_range(-8i32..=8)).clamp(0, 44) as usize;
                let counts = if rng.random_bool(0.15) {
                    CellCounts { hits: 3, misses: 1 }
                } else {
                    CellCounts { hits: 0, misses: 4 }
                };
                grid.set(y * 60 + x, counts);
            }
            map.compute(&grid, &params);
            let by_counts = map.traversable().to_bools();
            // The path a clearance too large for the obstacle counts takes, on a cleared map:
            // every cell it should set, it must set itself.
            map.traversable.reset(grid.counts().len());
            map.traversable_from_distance_transform(&grid, 9.0);
            let obstacle: Vec<bool> =
                grid.counts().iter().map(|c| !c.is_unknown() && c.probability() > 0.25).collect();
            let full = brute_force_squared_distance(60, 45, &obstacle);
            for (i, c) in grid.counts().iter().enumerate() {
                let expected = !c.is_unknown() && c.probability() <= 0.25 && full[i] >= 9.0;
                assert_eq!(by_counts[i], expected, "round {round} cell {i}, by the obstacle counts");
                assert_eq!(
                    map.is_traversable(i),
                    expected,
                    "round {round} cell {i}, by the distance transform"
                );
                if !c.is_unknown() {
                    assert!((map.clearance_m(i) - f64::from(full[i]).sqrt() * 0.05).abs() < 1e-9, "cell {i}");
                }
            }
        }
    }
}
