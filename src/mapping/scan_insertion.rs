//! The ray model of the reflection grid (Holz et al. 2010, sec. 2.1): [`integrate_scan`] counts a miss in
//! every cell a beam passes and a hit where it returns, [`retract_scan`] takes that back, and a
//! [`MapReplica`] follows the map owner's [`MapUpdate`]s, rebases included.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{ClassChanges, ReflectionGrid};
use crate::message::{MapUpdate, RebasedInsertion, Scan, ScanInsertion};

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
    /// Rebases followed by building the grid again from the whole history.
    pub rebuilds: u64,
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

/// The readings of `scan`, taken at `sensor_pose_in_map`, that [`integrate_scan`] skips as
/// invalid (its [`InsertionStats::invalid_readings`]), without a grid.
pub fn invalid_readings(sensor_pose_in_map: Pose2, scan: &Scan) -> u64 {
    if !sensor_pose_in_map.is_finite() {
        return scan.ranges_m.len() as u64;
    }
    let range_max_m = f64::from(scan.range_max_m);
    scan.ranges_m.iter().filter(|&&r| beam_of(r, range_max_m).is_none()).count() as u64
}

/// A reading as a beam: its length and whether it returned (`+inf`: no return, a beam of the
/// range maximum), or `None` for an invalid reading (NaN, negative, `-inf`, finite beyond the
/// maximum, or `+inf` without a finite maximum).
fn beam_of(r: f32, range_max_m: f64) -> Option<(f64, bool)> {
    if r.is_finite() && r >= 0.0 && f64::from(r) <= range_max_m {
        Some((f64::from(r), true))
    } else if r == f32::INFINITY && range_max_m.is_finite() {
        Some((range_max_m, false))
    } else {
        None
    }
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
        let Some((range_m, is_return)) = beam_of(r, range_max_m) else {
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
    /// The grid is exactly the history's insertions (it started empty, every insertion is in
    /// the history, no cell was set by an override): a rebase may build it again from them.
    grid_is_history: bool,
}

impl MapReplica {
    pub fn new(grid: ReflectionGrid, keep_history: bool) -> Self {
        let grid_is_history = keep_history && grid.observed_cells() == 0;
        Self { grid, history: keep_history.then(Vec::new), grid_is_history }
    }

    /// Starts keeping every insertion from now on (`keep`), or drops the history kept so far.
    pub fn keep_history(&mut self, keep: bool) {
        match (keep, self.history.is_some()) {
            (true, false) => {
                self.history = Some(Vec::new());
                self.grid_is_history = self.grid.observed_cells() == 0;
            }
            (false, true) => self.history = None,
            _ => {}
        }
    }

    pub fn grid(&self) -> &ReflectionGrid {
        &self.grid
    }

    /// The grid's class journal: see [`ReflectionGrid::take_class_changes`].
    pub fn take_class_changes(&mut self, out: &mut Vec<u32>) -> ClassChanges {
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
        if !update.rebase.is_empty() {
            self.rebase(&update.rebase, &mut stats);
        }
        let s = apply_map_update(&mut self.grid, update, on_hit);
        stats.invalid_readings += s.invalid_readings;
        stats.beams += s.beams;
        self.grid_is_history &= update.cells.is_empty();
        if let Some(history) = &mut self.history {
            for insertion in &update.insertions {
                // Ticks only grow; an out-of-order insertion could not be found by a rebase.
                if history.last().is_none_or(|last| last.scan.tick < insertion.scan.tick) {
                    history.push(insertion.clone());
                } else {
                    self.grid_is_history = false;
                }
            }
        }
        stats
    }

    /// Moves past insertions to their corrected poses. Each moved scan is taken back at its old
    /// pose and integrated at its new one; when more than half the history moves (a loop
    /// closure's optimisation moves nearly every pose), the grid is built again from the history
    /// instead, one integration per scan instead of two. Counts are sums of integers, so both
    /// give the same grid (and the same observed bounds: a rebuild keeps them, as retractions do).
    fn rebase(&mut self, moves: &[RebasedInsertion], stats: &mut InsertionStats) {
        let Some(history) = &mut self.history else {
            stats.rebase_unknown += moves.len() as u64;
            return;
        };
        let rebuild = self.grid_is_history && moves.len() * REBUILD_WHEN_MOVED_OVER > history.len();
        for moved in moves {
            match history.binary_search_by_key(&moved.tick, |i| i.scan.tick) {
                Ok(at) => {
                    let entry = &mut history[at];
                    if !rebuild {
                        retract_scan(&mut self.grid, entry.sensor_pose_in_map, &entry.scan);
                        integrate_scan(&mut self.grid, moved.sensor_pose_in_map, &entry.scan, |_| {});
                    }
                    entry.sensor_pose_in_map = moved.sensor_pose_in_map;
                    stats.rebased += 1;
                }
                Err(_) => stats.rebase_unknown += 1,
            }
        }
        if rebuild {
            self.grid.clear_observations();
            for entry in history.iter() {
                integrate_scan(&mut self.grid, entry.sensor_pose_in_map, &entry.scan, |_| {});
            }
            stats.rebuilds += 1;
        }
    }
}

/// A rebase that moves more than 1 / this of the history rebuilds the grid
/// ([`MapReplica::rebase`]): a retraction and an integration per moved scan cost as much as one
/// integration of twice as many.
const REBUILD_WHEN_MOVED_OVER: usize = 2;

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

    /// A rebase that moves most of the history (built again from it) and one that moves a few
    /// scans (taken back and integrated again) both end where scans inserted at the corrected
    /// poses in the first place do; and the rebuilt grid's class journal notes every cell whose
    /// class changed.
    #[test]
    fn a_rebuild_and_single_moves_give_the_grid_of_the_corrected_poses() {
        let g = GridGeometry::new(WorldPoint::new(-8.0, -8.0), 0.05, 320, 320);
        let ins = |pose, s: Scan| ScanInsertion { sensor_pose_in_map: pose, scan: s.into() };
        let poses: Vec<Pose2> =
            (0..6).map(|i| Pose2::new(0.4 * i as f64, 0.1 * i as f64, 0.3 * i as f64)).collect();
        let corrected: Vec<Pose2> =
            poses.iter().map(|p| Pose2::new(p.x_m + 0.03, p.y_m - 0.11, p.theta_rad + 0.05)).collect();
        let inserted = |at: &[Pose2]| {
            let mut grid = ReflectionGrid::new(g);
            grid.enable_class_journal(g.len());
            let mut replica = MapReplica::new(grid, true);
            for (t, &pose) in at.iter().enumerate() {
                replica.apply(
                    &update(t as u64, vec![], vec![ins(pose, scan(t as u64, 1.5 + t as f32))]),
                    |_| {},
                );
            }
            replica
        };
        let moves = |ticks: std::ops::Range<usize>| -> Vec<RebasedInsertion> {
            ticks.map(|t| RebasedInsertion { tick: t as u64, sensor_pose_in_map: corrected[t] }).collect()
        };
        // The last two stay where they were.
        let target: Vec<Pose2> = (0..6).map(|t| if t < 4 { corrected[t] } else { poses[t] }).collect();
        let fresh = inserted(&target);

        let mut rebuilt = inserted(&poses);
        let before: Vec<_> = (0..g.len()).map(|f| rebuilt.grid().get(f)).collect();
        let _ = rebuilt.take_class_changes(&mut Vec::new());
        let stats = rebuilt.apply(&update(6, moves(0..4), vec![]), |_| {});
        assert_eq!((stats.rebased, stats.rebase_unknown, stats.rebuilds), (4, 0, 1));
        let mut noted = Vec::new();
        assert_eq!(rebuilt.take_class_changes(&mut noted), ClassChanges::Listed);
        let noted: std::collections::HashSet<u32> = noted.into_iter().collect();
        for (f, old) in before.iter().enumerate() {
            let new = rebuilt.grid().get(f);
            if old.is_unknown() != new.is_unknown() || (old.hits > 0 || new.hits > 0) && *old != new {
                assert!(noted.contains(&(f as u32)), "cell {f} changed class unnoted: {old:?} -> {new:?}");
            }
        }

        let mut one_by_one = inserted(&poses);
        for t in 0..4 {
            let stats = one_by_one.apply(&update(6 + t as u64, moves(t..t + 1), vec![]), |_| {});
            assert_eq!((stats.rebased, stats.rebuilds), (1, 0));
        }
        for replica in [&rebuilt, &one_by_one] {
            assert!(replica.grid().counts() == fresh.grid().counts(), "the rebased replica differs");
            assert_eq!(replica.grid().observed_cells(), fresh.grid().observed_cells());
            for f in 0..g.len() {
                assert_eq!(replica.grid().is_unknown(f), fresh.grid().is_unknown(f), "known bit of {f}");
            }
        }
        // Both keep the bounds of everything ever observed, old poses included.
        assert_eq!(rebuilt.grid().observed_bounds(), one_by_one.grid().observed_bounds());
        let old_bounds = inserted(&poses).grid().observed_bounds().unwrap();
        let kept = rebuilt.grid().observed_bounds().unwrap();
        assert!(
            kept.0 <= old_bounds.0
                && kept.1 <= old_bounds.1
                && kept.2 >= old_bounds.2
                && kept.3 >= old_bounds.3
        );
    }

    /// A replica whose grid holds more than its history (a cell override) never rebuilds.
    #[test]
    fn a_replica_with_an_override_moves_scans_one_by_one() {
        let g = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 200, 200);
        let ins = |pose, s: Scan| ScanInsertion { sensor_pose_in_map: pose, scan: s.into() };
        let mut replica = MapReplica::new(ReflectionGrid::new(g), true);
        let mut first = update(0, vec![], vec![ins(Pose2::new(0.0, 0.0, 0.0), scan(0, 2.0))]);
        first.cells.push(crate::message::CellUpdate {
            flat_index: 7,
            counts: crate::grid::CellCounts { hits: 3, misses: 0 },
        });
        replica.apply(&first, |_| {});
        let moved = RebasedInsertion { tick: 0, sensor_pose_in_map: Pose2::new(0.1, 0.0, 0.0) };
        let stats = replica.apply(&update(1, vec![moved], vec![]), |_| {});
        assert_eq!((stats.rebased, stats.rebuilds), (1, 0));
        assert_eq!(replica.grid().get(7).hits, 3, "the override survives");
    }
}
