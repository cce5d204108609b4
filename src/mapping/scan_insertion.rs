//! The ray model of the reflection grid (Holz et al. 2010, sec. 2.1): [`integrate_scan`] counts a miss in
//! every cell a beam passes and a hit where it returns, [`retract_scan`] takes that back, and a
//! [`MapReplica`] follows the map owner's [`MapUpdate`]s, rebases included.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::ReflectionGrid;
use crate::message::{MapUpdate, Scan, ScanInsertion};

/// What inserting scans did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InsertionStats {
    /// Readings skipped as invalid (NaN, negative, or finite beyond the range maximum).
    pub invalid_readings: u64,
    /// Beams integrated.
    pub beams: u64,
    /// Past insertions moved to a corrected pose.
    pub rebased: u64,
    /// Rebase entries for a tick this replica holds no insertion of (it joined late, or keeps no
    /// history): skipped.
    pub rebase_unknown: u64,
}

/// Integrates `scan`, taken at `sensor_pose_in_map`, into `grid` by ray traversal: one miss in each
/// cell a beam passes, one hit in the cell where it returns; a beam without return (`+inf`) counts
/// misses up to the range maximum. `on_hit` sees the flat index of every cell that got a hit.
pub fn integrate_scan(
    grid: &mut ReflectionGrid,
    sensor_pose_in_map: Pose2,
    scan: &Scan,
    on_hit: impl FnMut(usize),
) -> InsertionStats {
    scan_beams::<false>(grid, sensor_pose_in_map, scan, on_hit)
}

/// Takes back exactly what [`integrate_scan`] with the same arguments added.
pub fn retract_scan(grid: &mut ReflectionGrid, sensor_pose_in_map: Pose2, scan: &Scan) -> InsertionStats {
    scan_beams::<true>(grid, sensor_pose_in_map, scan, |_| {})
}

fn scan_beams<const RETRACT: bool>(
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
        if RETRACT {
            grid.retract_beam(origin, end, is_return);
        } else {
            grid.integrate_beam(origin, end, is_return);
        }
        stats.beams += 1;
        if is_return && let Some(flat) = geometry.flat_index(geometry.cell_of(end)) {
            on_hit(flat);
        }
    }
    stats
}

/// A replica of the reflection grid, kept identical to the map owner's by applying the owner's
/// [`MapUpdate`]s in tick order. With a history it also keeps every insertion it applied, so that
/// it can follow a rebase (past insertions moved to corrected poses after a loop closure); without
/// one (truth localization, or a SLAM without loop closure, where no rebase ever comes) it keeps
/// nothing and counts any rebase entry as unknown.
#[derive(Debug, Clone)]
pub struct MapReplica {
    grid: ReflectionGrid,
    /// Every insertion applied, in ascending tick order, with its current pose.
    history: Option<Vec<ScanInsertion>>,
}

impl MapReplica {
    pub fn new(grid: ReflectionGrid, keep_history: bool) -> Self {
        Self { grid, history: keep_history.then(Vec::new) }
    }

    /// Starts keeping every insertion from now on (`keep`), or drops the history kept so far.
    pub fn keep_history(&mut self, keep: bool) {
        match (keep, self.history.is_some()) {
            (true, false) => self.history = Some(Vec::new()),
            (false, true) => self.history = None,
            _ => {}
        }
    }

    pub fn grid(&self) -> &ReflectionGrid {
        &self.grid
    }

    /// The grid's class journal: see [`ReflectionGrid::take_class_changes`].
    pub fn take_class_changes(&mut self, out: &mut Vec<u32>) -> bool {
        self.grid.take_class_changes(out)
    }

    pub fn into_grid(self) -> ReflectionGrid {
        self.grid
    }

    /// The insertions applied so far (empty without a history).
    pub fn history(&self) -> &[ScanInsertion] {
        self.history.as_deref().unwrap_or(&[])
    }

    /// Applies `update`: its rebase, its scan insertions, then its cell overrides. Cell indices
    /// outside the grid are skipped and counted as invalid. `on_hit` sees the cells hit by this
    /// tick's insertions (not by rebased ones).
    pub fn apply(&mut self, update: &MapUpdate, on_hit: impl FnMut(usize)) -> InsertionStats {
        let mut stats = InsertionStats::default();
        for moved in &update.rebase {
            let found = self
                .history
                .as_mut()
                .and_then(|h| h.binary_search_by_key(&moved.tick, |i| i.scan.tick).ok().map(|at| &mut h[at]));
            match found {
                Some(entry) => {
                    retract_scan(&mut self.grid, entry.sensor_pose_in_map, &entry.scan);
                    entry.sensor_pose_in_map = moved.sensor_pose_in_map;
                    integrate_scan(&mut self.grid, entry.sensor_pose_in_map, &entry.scan, |_| {});
                    stats.rebased += 1;
                }
                None => stats.rebase_unknown += 1,
            }
        }
        let s = apply_map_update(&mut self.grid, update, on_hit);
        stats.invalid_readings += s.invalid_readings;
        stats.beams += s.beams;
        if let Some(history) = &mut self.history {
            for insertion in &update.insertions {
                // Ticks only grow; an out-of-order insertion could not be found by a rebase.
                if history.last().is_none_or(|last| last.scan.tick < insertion.scan.tick) {
                    history.push(insertion.clone());
                }
            }
        }
        stats
    }
}

/// Applies a map update's scan insertions and cell overrides (not its rebase: see
/// [`MapReplica`]) to a grid. Cell indices outside the grid are skipped and counted as invalid.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Pose2, WorldPoint};
    use crate::grid::GridGeometry;
    use crate::message::RebasedInsertion;

    fn scan(tick: u64, range_m: f32) -> Scan {
        let n = 181;
        Scan {
            tick,
            angle_min_rad: -std::f64::consts::FRAC_PI_2,
            angle_increment_rad: std::f64::consts::PI / (n - 1) as f64,
            range_max_m: 8.0,
            ranges_m: (0..n)
                .map(|i| if i % 7 == 0 { f32::INFINITY } else { range_m + 0.01 * i as f32 })
                .collect(),
        }
    }

    fn update(tick: u64, rebase: Vec<RebasedInsertion>, insertions: Vec<ScanInsertion>) -> MapUpdate {
        MapUpdate { tick, rebase, insertions, cells: Vec::new() }
    }

    /// A replica that moves a past insertion ends exactly where one that had inserted it at the
    /// new pose in the first place does; one without a history counts the rebase as unknown.
    #[test]
    fn a_rebase_equals_inserting_at_the_corrected_pose() {
        let g = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 200, 200);
        let (a, b) = (Pose2::new(0.0, 0.0, 0.1), Pose2::new(0.5, 0.2, 0.4));
        let a_corrected = Pose2::new(0.07, -0.04, 0.13);
        let ins = |pose, s: Scan| ScanInsertion { sensor_pose_in_map: pose, scan: s.into() };
        let mut replica = MapReplica::new(ReflectionGrid::new(g), true);
        replica.apply(&update(0, vec![], vec![ins(a, scan(0, 2.0))]), |_| {});
        replica.apply(&update(1, vec![], vec![ins(b, scan(1, 3.0))]), |_| {});
        let moved = RebasedInsertion { tick: 0, sensor_pose_in_map: a_corrected };
        let stats = replica.apply(&update(2, vec![moved], vec![]), |_| {});
        assert_eq!((stats.rebased, stats.rebase_unknown), (1, 0));

        let mut fresh = MapReplica::new(ReflectionGrid::new(g), false);
        fresh.apply(&update(0, vec![], vec![ins(a_corrected, scan(0, 2.0))]), |_| {});
        fresh.apply(&update(1, vec![], vec![ins(b, scan(1, 3.0))]), |_| {});
        assert!(replica.grid().counts() == fresh.grid().counts(), "the rebased replica differs");
        assert_eq!(replica.grid().observed_cells(), fresh.grid().observed_cells());
        assert_eq!(replica.history()[0].sensor_pose_in_map, a_corrected);

        let stats = fresh.apply(&update(3, vec![moved], vec![]), |_| {});
        assert_eq!((stats.rebased, stats.rebase_unknown), (0, 1));
    }
}
