use crate::geometry::{Pose2, WorldPoint};
use crate::grid::ReflectionGrid;
use crate::message::{MapUpdate, Scan};

/// What inserting scans did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InsertionStats {
    /// Readings skipped as invalid (NaN, negative, or finite beyond the range maximum).
    pub invalid_readings: u64,
    /// Beams integrated.
    pub beams: u64,
}

/// Integrates `scan`, taken at `sensor_pose_in_map`, into `grid` by ray traversal: one miss in each
/// cell a beam passes, one hit in the cell where it returns; a beam without return (`+inf`) counts
/// misses up to the range maximum. `on_hit` sees the flat index of every cell that got a hit.
pub fn integrate_scan(
    grid: &mut ReflectionGrid,
    sensor_pose_in_map: Pose2,
    scan: &Scan,
    mut on_hit: impl FnMut(usize),
) -> InsertionStats {
    let mut stats = InsertionStats::default();
    if !sensor_pose_in_map.is_finite() {
        stats.invalid_readings = scan.ranges_m.len() as u64;
        return stats;
    }
    let origin = sensor_pose_in_map.position();
    let range_max_m = f64::from(scan.range_max_m);
    let geometry = *grid.geometry();
    for (i, &r) in scan.ranges_m.iter().enumerate() {
        let (range_m, is_return) = if r.is_finite() && r >= 0.0 && f64::from(r) <= range_max_m {
            (f64::from(r), true)
        } else if r == f32::INFINITY && range_max_m.is_finite() {
            (range_max_m, false)
        } else {
            stats.invalid_readings += 1;
            continue;
        };
        let angle = sensor_pose_in_map.theta_rad + scan.beam_angle_rad(i);
        let end = WorldPoint::new(origin.x_m + range_m * angle.cos(), origin.y_m + range_m * angle.sin());
        grid.integrate_beam(origin, end, is_return);
        stats.beams += 1;
        if is_return {
            if let Some(flat) = geometry.flat_index(geometry.cell_of(end)) {
                on_hit(flat);
            }
        }
    }
    stats
}

/// Applies a map update to a replica of the grid: its scan insertions first, then its cell
/// overrides. Cell indices outside the grid are skipped and counted as invalid.
pub fn apply_map_update(
    grid: &mut ReflectionGrid,
    update: &MapUpdate,
    mut on_hit: impl FnMut(usize),
) -> InsertionStats {
    let mut stats = InsertionStats::default();
    for insertion in &update.insertions {
        let s = integrate_scan(grid, insertion.sensor_pose_in_map, &insertion.scan, &mut on_hit);
        stats.invalid_readings += s.invalid_readings;
        stats.beams += s.beams;
    }
    let len = grid.geometry().len();
    for cell in &update.cells {
        let flat = cell.flat_index as usize;
        if flat < len {
            grid.set(flat, cell.counts);
        } else {
            stats.invalid_readings += 1;
        }
    }
    stats
}
