//! [`ClearanceProbe`]: whether an observed cell is at least some distance from every obstacle
//! cell, read from the obstacle bits the traversability map keeps, without a distance transform of
//! the whole observed box (4 bytes a cell: 16 MB on `ipa_office_g`). The explorer's escape region
//! asks it of at most a few tens of thousands of cells; it gives exactly what
//! [`TraversabilityMap::clearance_m`] compared against the same distance gives.

use super::{ReflectionGrid, TraversabilityMap};

/// The cell offsets at which an obstacle leaves a cell less than `min_clearance_m`; made by
/// [`TraversabilityMap::clearance_probe`], asked through [`TraversabilityMap::has_clearance`].
#[derive(Debug, Clone)]
pub struct ClearanceProbe {
    min_clearance_m: f64,
    /// `(dx, dy)` with `√(dx² + dy²) · resolution < min_clearance_m`, as the clearance computes it.
    offsets: Vec<(i32, i32)>,
}

impl TraversabilityMap {
    /// A probe for clearances of at least `min_clearance_m` on the map as it stands after the last
    /// [`Self::compute`] or [`Self::update`] with `grid`. Without obstacle counts (a clearance
    /// too large for them) it computes the distance transform, as [`Self::refresh_clearance`].
    pub fn clearance_probe(&mut self, grid: &ReflectionGrid, min_clearance_m: f64) -> ClearanceProbe {
        if self.obstacle_counts.is_none() {
            self.refresh_clearance(grid);
        }
        let resolution_m = grid.geometry().resolution_m;
        // The largest offset that can be closer than the clearance, bounded by the grid.
        let side = i64::from(grid.geometry().width.max(grid.geometry().height));
        let reach = if min_clearance_m > 0.0 { (min_clearance_m / resolution_m).ceil() } else { 0.0 };
        let r = (reach.min(side as f64)) as i32;
        let mut offsets = Vec::new();
        for dy in -r..=r {
            for dx in -r..=r {
                // The clearance is the square root of an f32 squared distance in cells, in metres.
                let d_sq_cells = (i64::from(dx) * i64::from(dx) + i64::from(dy) * i64::from(dy)) as f32;
                if f64::from(d_sq_cells).sqrt() * resolution_m < min_clearance_m {
                    offsets.push((dx, dy));
                }
            }
        }
        ClearanceProbe { min_clearance_m, offsets }
    }

    /// Whether observed cell `flat` has `clearance_m(flat) >= min_clearance_m` (the probe's):
    /// no obstacle cell at any of the probe's offsets. `false` outside the grid (clearance 0)
    /// for a positive clearance. For an unknown cell outside the observed box the distance
    /// transform reads infinity and this may differ: ask of observed cells.
    pub fn has_clearance(&self, probe: &ClearanceProbe, flat: usize) -> bool {
        let Some(counts) = &self.obstacle_counts else {
            return self.clearance_m(flat) >= probe.min_clearance_m;
        };
        let n = self.traversable().len();
        if flat >= n {
            return 0.0 >= probe.min_clearance_m;
        }
        let width = self.grid_width();
        let (w, h) = (width as i64, (n / width.max(1)) as i64);
        let (x, y) = ((flat % width) as i64, (flat / width) as i64);
        !probe.offsets.iter().any(|&(dx, dy)| {
            let (nx, ny) = (x + i64::from(dx), y + i64::from(dy));
            nx >= 0 && ny >= 0 && nx < w && ny < h && counts.is_obstacle((ny * w + nx) as usize)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::{CellCounts, GridGeometry, TraversabilityParams};
    use rand::{Rng, SeedableRng};

    /// On random maps and clearances, the probe says what the distance transform says, for every
    /// observed cell, also after updates; and with a clearance too large for the obstacle counts.
    #[test]
    fn the_probe_agrees_with_the_distance_transform() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xc1);
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 70, 50);
        for params in [
            TraversabilityParams::default(),
            TraversabilityParams { p_free: 0.25, clearance_m: 0.0 },
            // 8 m: more than the counts hold, so the probe falls back on the transform.
            TraversabilityParams { p_free: 0.25, clearance_m: 8.0 },
        ] {
            let mut grid = ReflectionGrid::new(geometry);
            grid.enable_class_journal(geometry.len());
            let (mut map, mut changed) = (TraversabilityMap::default(), Vec::new());
            for round in 0..5 {
                for _ in 0..400 {
                    let flat = rng.random_range(0..geometry.len());
                    let counts = if rng.random_bool(0.1) {
                        CellCounts { hits: 3, misses: 1 }
                    } else {
                        CellCounts { hits: 0, misses: 2 }
                    };
                    grid.set(flat, counts);
                }
                let _ = grid.take_class_changes(&mut changed);
                if round == 0 {
                    map.compute(&grid, &params);
                } else {
                    map.update(&grid, &params, &changed, &mut Vec::new());
                }
                let mut reference = TraversabilityMap::default();
                reference.compute(&grid, &params);
                reference.refresh_clearance(&grid);
                for min_clearance_m in [0.0, 0.05, 0.07, 0.1, 0.2571, 0.3, 0.41] {
                    let probe = map.clearance_probe(&grid, min_clearance_m);
                    for flat in (0..geometry.len()).filter(|&f| !grid.get(f).is_unknown()) {
                        assert_eq!(
                            map.has_clearance(&probe, flat),
                            reference.clearance_m(flat) >= min_clearance_m,
                            "clearance {min_clearance_m} m, cell {flat}, round {round}, {params:?}"
                        );
                    }
                    assert!(!map.has_clearance(&probe, geometry.len()) || min_clearance_m <= 0.0);
                }
            }
        }
    }
}
