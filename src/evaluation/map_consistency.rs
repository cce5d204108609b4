//! Map consistency: how many of the obstacles the map observed are not where the world has one.
//! A map built on a drifting pose estimate puts walls beside the true walls; a map built on the
//! true pose puts them on the true walls up to the cell quantisation.

use crate::geometry::WorldPoint;
use crate::grid::{CellIndex, ReflectionGrid};
use crate::world::World;

/// An observed obstacle cell is consistent if its centre lies within this distance of a true
/// obstacle: two cells of the 5 cm grids in use (one for the quantisation of the hit into a cell,
/// one for the laser's range noise), well below the 0.3 m shift a drifted map shows.
pub const MAP_CONSISTENCY_TOLERANCE_M: f64 = 0.10;

/// The map's observed obstacles measured against the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapConsistency {
    /// Observed map cells with a reflection probability above `p_free`.
    pub occupied_cells: u64,
    /// The fraction of `occupied_cells` whose centre is farther than the tolerance from every
    /// obstacle of the world; `None` without occupied cells.
    pub inconsistent_fraction: Option<f64>,
}

/// Distance in metres from the map point `(x_m, y_m)` to the nearest obstacle cell of `world`
/// (cells as squares; outside the image counts as obstacle, as in [`World`]), searched only up to
/// `limit_m`: `None` if every obstacle is farther.
fn obstacle_distance_within_m(world: &World, x_m: f64, y_m: f64, limit_m: f64) -> Option<f64> {
    let g = world.geometry();
    let res = g.resolution_m;
    let fx = (x_m - g.origin.x_m) / res;
    let fy = (y_m - g.origin.y_m) / res;
    if !(fx.is_finite() && fy.is_finite()) {
        return None;
    }
    let (cx, cy) = (fx.floor() as i64, fy.floor() as i64);
    let reach = (limit_m / res).ceil() as i64 + 1;
    let mut best: Option<f64> = None;
    for y in cy - reach..=cy + reach {
        for x in cx - reach..=cx + reach {
            let (Ok(xi), Ok(yi)) = (i32::try_from(x), i32::try_from(y)) else { continue };
            if world.is_free(CellIndex::new(xi, yi)) {
                continue;
            }
            // Point-to-square distance, in cells.
            let dx = (x as f64 - fx).max(fx - (x + 1) as f64).max(0.0);
            let dy = (y as f64 - fy).max(fy - (y + 1) as f64).max(0.0);
            let d_m = dx.hypot(dy) * res;
            if d_m <= limit_m && best.is_none_or(|b| d_m < b) {
                best = Some(d_m);
            }
        }
    }
    best
}

/// Measures `map` (in the map frame, which starts at the world frame) against `world`: the
/// observed cells with `p > p_free` (the explorer's obstacles) whose centre lies farther than
/// `tolerance_m` from any true obstacle.
pub fn map_consistency(map: &ReflectionGrid, world: &World, p_free: f32, tolerance_m: f64) -> MapConsistency {
    map_consistency_in(map, world, p_free, tolerance_m, |p| p)
}

/// [`map_consistency`] of a map whose frame is not the world's: each cell centre is taken into
/// the world frame by `map_to_world` first (for example by the trajectory's best alignment,
/// [`super::TrajectoryAlignment::map_to_world`]).
pub fn map_consistency_in(
    map: &ReflectionGrid,
    world: &World,
    p_free: f32,
    tolerance_m: f64,
    map_to_world: impl Fn(WorldPoint) -> WorldPoint,
) -> MapConsistency {
    let g = map.geometry();
    let (mut occupied, mut inconsistent) = (0u64, 0u64);
    for (flat, counts) in map.counts().iter().enumerate() {
        if counts.is_unknown() || counts.probability() <= p_free {
            continue;
        }
        occupied += 1;
        let centre = map_to_world(g.center_of(g.cell_at(flat)));
        if obstacle_distance_within_m(world, centre.x_m, centre.y_m, tolerance_m).is_none() {
            inconsistent += 1;
        }
    }
    MapConsistency {
        occupied_cells: occupied,
        inconsistent_fraction: (occupied > 0).then(|| inconsistent as f64 / occupied as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::{CellCounts, GridGeometry};

    const RES_M: f64 = 0.05;

    /// A 5 m × 5 m image with a room of one-cell walls (cells 10 to 89) and a 10-cell pillar in
    /// it; the image outside the room is free, so that walls moved outwards are off obstacles.
    fn room() -> World {
        let g = GridGeometry::new(WorldPoint::new(-1.0, -1.0), RES_M, 100, 100);
        let free = (0..g.len())
            .map(|i| {
                let c = g.cell_at(i);
                let on = |v: i32| v == 10 || v == 89;
                let inside = |v: i32| (10..=89).contains(&v);
                let wall = (on(c.x) && inside(c.y)) || (on(c.y) && inside(c.x));
                let pillar = (40..50).contains(&c.x) && (40..50).contains(&c.y);
                !wall && !pillar
            })
            .collect();
        World::from_free_mask("room", g, free).unwrap()
    }

    /// What a laser inside the room observes, moved by `shift_m`: hits on the obstacle cells next
    /// to the room's free space, misses on the room's free cells; the map grid may be coarser
    /// than the world's.
    fn map_of(world: &World, shift_m: (f64, f64), res_m: f64) -> ReflectionGrid {
        let wg = world.geometry();
        let side = (6.0 / res_m).round() as u32;
        let mg = GridGeometry::new(WorldPoint::new(-1.5, -1.5), res_m, side, side);
        let mut map = ReflectionGrid::new(mg);
        let in_room = |c: CellIndex| (11..89).contains(&c.x) && (11..89).contains(&c.y);
        for i in 0..wg.len() {
            let c = wg.cell_at(i);
            let free = world.is_free_flat(i);
            let surface = !free
                && (-1..=1).any(|dy| {
                    (-1..=1).any(|dx| {
                        let n = CellIndex::new(c.x + dx, c.y + dy);
                        in_room(n) && world.is_free(n)
                    })
                });
            if !(surface || (free && in_room(c))) {
                continue;
            }
            let p = wg.center_of(c);
            let moved = WorldPoint::new(p.x_m + shift_m.0, p.y_m + shift_m.1);
            let Some(flat) = mg.flat_index(mg.cell_of(moved)) else { continue };
            let old = map.get(flat);
            map.set(
                flat,
                if free {
                    CellCounts { hits: old.hits, misses: old.misses + 1 }
                } else {
                    CellCounts { hits: old.hits + 1, misses: old.misses }
                },
            );
        }
        map
    }

    #[test]
    fn a_map_of_the_true_walls_is_consistent() {
        let world = room();
        for res_m in [0.05, 0.1] {
            let c = map_consistency(
                &map_of(&world, (0.0, 0.0), res_m),
                &world,
                0.25,
                MAP_CONSISTENCY_TOLERANCE_M,
            );
            assert!(c.occupied_cells > 150, "{c:?}");
            assert_eq!(c.inconsistent_fraction, Some(0.0), "resolution {res_m}: {c:?}");
        }
    }

    #[test]
    fn a_shifted_map_is_inconsistent() {
        let world = room();
        let d = 0.3 / std::f64::consts::SQRT_2;
        let c = map_consistency(&map_of(&world, (d, d), RES_M), &world, 0.25, MAP_CONSISTENCY_TOLERANCE_M);
        // Every wall moves 0.21 m off itself; only part of the pillar's outline lands on the
        // pillar.
        let f = c.inconsistent_fraction.unwrap();
        assert!(f > 0.8, "{c:?}");
        // A shift within the tolerance is not counted.
        let c =
            map_consistency(&map_of(&world, (0.05, 0.0), RES_M), &world, 0.25, MAP_CONSISTENCY_TOLERANCE_M);
        assert_eq!(c.inconsistent_fraction, Some(0.0), "{c:?}");
    }

    #[test]
    fn a_shifted_map_taken_back_into_the_world_frame_is_consistent() {
        let world = room();
        let d = 0.3 / std::f64::consts::SQRT_2;
        let map = map_of(&world, (d, d), RES_M);
        let back = |p: WorldPoint| WorldPoint::new(p.x_m - d, p.y_m - d);
        let c = map_consistency_in(&map, &world, 0.25, MAP_CONSISTENCY_TOLERANCE_M, back);
        assert_eq!(c.inconsistent_fraction, Some(0.0), "{c:?}");
        assert_eq!(
            c.occupied_cells,
            map_consistency(&map, &world, 0.25, MAP_CONSISTENCY_TOLERANCE_M).occupied_cells
        );
    }

    #[test]
    fn an_empty_map_has_no_fraction() {
        let world = room();
        let map = ReflectionGrid::new(*world.geometry());
        let c = map_consistency(&map, &world, 0.25, MAP_CONSISTENCY_TOLERANCE_M);
        assert_eq!(c, MapConsistency { occupied_cells: 0, inconsistent_fraction: None });
    }

    #[test]
    fn distance_to_obstacle_squares() {
        let world = room();
        // The pillar spans x and y in [1.0, 1.5); a point 0.04 m left of it.
        let d = obstacle_distance_within_m(&world, 0.96, 1.25, 0.1).unwrap();
        assert!((d - 0.04).abs() < 1e-9, "{d}");
        assert_eq!(obstacle_distance_within_m(&world, 0.5, 0.5, 0.1), None);
        assert_eq!(obstacle_distance_within_m(&world, f64::NAN, 1.5, 0.1), None);
        // Outside the image is obstacle.
        assert_eq!(obstacle_distance_within_m(&world, -5.0, 0.0, 0.1), Some(0.0));
    }
}
