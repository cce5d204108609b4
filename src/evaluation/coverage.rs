use crate::geometry::WorldPoint;
use crate::grid::{DistanceTransform, ReflectionGrid};
use crate::world::{World, clearance_sq_cells};

/// The world's free cells that the robot's circular footprint can reach from the start: the
/// denominator of `coverage`.
pub struct CoverageReference {
    /// World-grid flat indices of the reference cells.
    cells: Vec<u32>,
    centers: Vec<WorldPoint>,
}

impl CoverageReference {
    /// Free cells within `radius_m` of a footprint centre that is reachable from `start` (an
    /// 8-connected flood fill over centres whose clearance is at least `radius_m`).
    pub fn new(world: &World, start: WorldPoint, radius_m: f64) -> Self {
        let g = *world.geometry();
        let (w, h) = (g.width as usize, g.height as usize);
        let r_cells = radius_m / g.resolution_m;
        let r_sq = (r_cells * r_cells) as f32;
        let clearance = clearance_sq_cells(world);
        let ok = |i: usize| world.is_free_flat(i) && clearance[i] >= r_sq;
        let mut reached = vec![false; w * h];
        let mut stack = Vec::new();
        if let Some(s) = g.flat_index(g.cell_of(start)) {
            if ok(s) {
                reached[s] = true;
                stack.push(s);
            }
        }
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !reached[j] && ok(j) {
                        reached[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        let mut to_centres = DistanceTransform::default();
        to_centres.compute(w, h, |i| reached[i]);
        let d = to_centres.squared_distance_cells();
        let cells: Vec<u32> =
            (0..w * h).filter(|&i| world.is_free_flat(i) && d[i] <= r_sq).map(|i| i as u32).collect();
        let centers = cells.iter().map(|&i| g.center_of(g.cell_at(i as usize))).collect();
        Self { cells, centers }
    }

    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// The fraction of reference cells whose centre lies in an observed cell of `map`.
    pub fn coverage(&self, map: &ReflectionGrid) -> f64 {
        self.coverage_in(map, |p| p)
    }

    /// [`Self::coverage`] of a map whose frame is not the world's: each reference centre is
    /// taken into the map frame by `world_to_map` first (for example by the inverse of the
    /// trajectory's best alignment, [`super::TrajectoryAlignment::world_to_map`]).
    pub fn coverage_in(&self, map: &ReflectionGrid, world_to_map: impl Fn(WorldPoint) -> WorldPoint) -> f64 {
        if self.cells.is_empty() {
            return 0.0;
        }
        let g = map.geometry();
        let observed = self
            .centers
            .iter()
            .map(|&p| world_to_map(p))
            .filter(|&p| g.flat_index(g.cell_of(p)).is_some_and(|i| !map.is_unknown(i)))
            .count();
        observed as f64 / self.cells.len() as f64
    }
}
