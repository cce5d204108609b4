//! [`TraversabilityMap::update`] against [`TraversabilityMap::compute`] on random scan sequences,
//! with the frontier candidates that follow them, and the grid's class journal against the classes
//! it must report.

use super::{
    CellCounts, ClassChanges, FrontierCandidates, GridGeometry, ReflectionGrid, TraversabilityMap,
    TraversabilityParams,
};
use crate::geometry::WorldPoint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What the planner reads of a cell: unknown, free or obstacle at `p_free`.
fn class(c: CellCounts, p_free: f32) -> u8 {
    if c.is_unknown() {
        0
    } else if c.probability() <= p_free {
        1
    } else {
        2
    }
}

#[test]
fn updates_equal_full_computation_on_random_scans_retractions_and_overrides() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x16);
    let params_list = [
        TraversabilityParams::default(),
        TraversabilityParams { p_free: 0.25, clearance_m: 0.15 },
        TraversabilityParams { p_free: 0.4, clearance_m: 0.0 },
        TraversabilityParams { p_free: 0.1, clearance_m: 0.42 },
    ];
    let mut overflows = 0;
    for (case, params) in params_list.iter().enumerate() {
        let geometry = GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.05, 90, 70);
        let mut grid = ReflectionGrid::new(geometry);
        // The explorer's limit: past it the journal overflows, and the map is computed whole.
        grid.enable_class_journal(TraversabilityMap::most_changes_updated(geometry.len()));
        let mut incremental = TraversabilityMap::default();
        let mut full = TraversabilityMap::default();
        let mut candidates = FrontierCandidates::default();
        let mut changed = Vec::new();
        let mut beams: Vec<(WorldPoint, WorldPoint, bool)> = Vec::new();
        let mut full_computations = 0;
        for round in 0..40 {
            let before: Vec<u8> = grid.counts().iter().map(|c| class(c, params.p_free)).collect();
            if round % 13 == 12 {
                // As a rebase starts: every observed cell back to unknown, more than the journal
                // lists.
                grid.clear_observations();
                beams.clear();
            }
            // A scan of 30 beams from somewhere in the grid, some retractions, some overrides.
            let origin = WorldPoint::new(rng.random_range(-0.9..3.4), rng.random_range(-1.9..1.4));
            for _ in 0..30 {
                let angle = rng.random_range(0.0..std::f64::consts::TAU);
                let range = rng.random_range(0.05..2.5);
                let end = WorldPoint::new(origin.x_m + range * angle.cos(), origin.y_m + range * angle.sin());
                let is_return = rng.random_bool(0.7);
                grid.integrate_beam(origin, end, is_return);
                beams.push((origin, end, is_return));
            }
            for _ in 0..rng.random_range(0..12) {
                if beams.is_empty() {
                    break;
                }
                let (o, e, r) = beams.swap_remove(rng.random_range(0..beams.len()));
                grid.retract_beam(o, e, r);
            }
            for _ in 0..rng.random_range(0..4) {
                let flat = rng.random_range(0..geometry.len());
                let counts = CellCounts { hits: rng.random_range(0..3), misses: rng.random_range(0..3) };
                grid.set(flat, counts);
            }
            let listed = grid.take_class_changes(&mut changed) == ClassChanges::Listed;
            overflows += usize::from(!listed);
            for (flat, &was) in before.iter().enumerate().filter(|_| listed) {
                if class(grid.get(flat), params.p_free) != was {
                    assert!(
                        changed.contains(&(flat as u32)),
                        "case {case} round {round}: cell {flat} not noted"
                    );
                }
            }
            let was: Vec<bool> = incremental.traversable().to_bools();
            let mut traversable_changed = Vec::new();
            let whole = if round == 0 || !listed {
                incremental.compute(&grid, params);
                true
            } else {
                incremental.update(&grid, params, &changed, &mut traversable_changed)
            };
            full.compute(&grid, params);
            assert_eq!(incremental.traversable(), full.traversable(), "case {case} round {round}");
            if !whole {
                for (flat, &t) in was.iter().enumerate() {
                    if incremental.is_traversable(flat) != t {
                        assert!(
                            traversable_changed.contains(&(flat as u32)),
                            "case {case}: {flat} not reported"
                        );
                    }
                }
            }
            if whole {
                candidates.compute(&grid, &incremental);
            } else {
                candidates.update(&grid, &incremental, &changed, &traversable_changed);
            }
            let mut got: Vec<u32> = candidates.iter().collect();
            got.sort_unstable();
            let want: Vec<u32> = (0..geometry.len() as u32)
                .filter(|&f| full.is_traversable(f as usize) && grid.has_unknown_neighbour(f as usize))
                .collect();
            assert_eq!(got, want, "case {case} round {round}: frontier candidates");
            assert_eq!(candidates.len(), want.len());
            if round % 5 == 0 {
                incremental.refresh_clearance(&grid);
                full.refresh_clearance(&grid);
                for flat in 0..geometry.len() {
                    assert_eq!(incremental.clearance_m(flat), full.clearance_m(flat), "cell {flat}");
                }
                assert_eq!(incremental.window(), full.window());
            }
            full_computations += usize::from(whole);
        }
        assert!(full_computations < 40, "case {case}: the updates were never incremental");
    }
    assert!(overflows > 0, "no scan changed enough cells to overflow the journal");
}

#[test]
fn a_grid_without_a_journal_reports_none() {
    let mut grid = ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 4, 4));
    grid.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(3.5, 0.5), true);
    let mut out = vec![1];
    assert_eq!(grid.take_class_changes(&mut out), ClassChanges::NotJournaled);
    assert!(out.is_empty());
}

/// A miss on a known cell without hits is the one event the journal skips; hits, misses on cells
/// with hits, and turning known are noted.
#[test]
fn the_journal_skips_only_misses_on_cells_without_hits() {
    let mut grid = ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 6, 1));
    grid.enable_class_journal(6);
    let mut out = Vec::new();
    grid.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(3.5, 0.5), true);
    assert_eq!(grid.take_class_changes(&mut out), ClassChanges::Listed);
    out.sort_unstable();
    assert_eq!(out, vec![0, 1, 2, 3], "three cells turned known, one was hit");
    grid.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(2.5, 0.5), false);
    assert_eq!(grid.take_class_changes(&mut out), ClassChanges::Listed);
    assert!(out.is_empty(), "misses on free cells change no class");
    grid.integrate_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(4.5, 0.5), false);
    assert_eq!(grid.take_class_changes(&mut out), ClassChanges::Listed);
    out.sort_unstable();
    assert_eq!(out, vec![3, 4], "a miss on the hit cell, and a cell turned known");
    grid.retract_beam(WorldPoint::new(0.5, 0.5), WorldPoint::new(4.5, 0.5), false);
    assert_eq!(grid.take_class_changes(&mut out), ClassChanges::Listed);
    out.sort_unstable();
    assert_eq!(out, vec![3, 4], "the hit cell's miss taken back, and a cell turned unknown");
}

/// A 20 × 20 grid: free cells (4 misses), a block of cells at probability 0.5 (an obstacle at
/// p_free 0.25, free at 0.6) and unknown cells around them.
fn half_grey_grid() -> ReflectionGrid {
    let mut grid = ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 20, 20));
    for y in 2..18 {
        for x in 2..18 {
            let grey = (8..12).contains(&x) && (8..12).contains(&y);
            let counts =
                if grey { CellCounts { hits: 2, misses: 2 } } else { CellCounts { hits: 0, misses: 4 } };
            grid.set(y * 20 + x, counts);
        }
    }
    grid
}

/// An update on a map never computed, or computed under other parameters, is a computation from
/// scratch: the same cells as `compute` under the new parameters, reported whole.
#[test]
fn an_update_before_any_compute_or_under_other_parameters_computes_from_scratch() {
    let grid = half_grey_grid();
    let strict = TraversabilityParams { p_free: 0.25, clearance_m: 0.1 };
    let lenient = TraversabilityParams { p_free: 0.6, ..strict };
    let computed = |params: &TraversabilityParams| {
        let mut m = TraversabilityMap::default();
        m.compute(&grid, params);
        m.traversable().to_bools()
    };
    assert_ne!(computed(&strict), computed(&lenient), "the parameters must matter on this grid");
    let mut out = Vec::new();
    let mut fresh = TraversabilityMap::default();
    assert!(fresh.update(&grid, &strict, &[210], &mut out), "a first update is whole");
    assert_eq!(fresh.traversable().to_bools(), computed(&strict));
    let mut map = TraversabilityMap::default();
    map.compute(&grid, &strict);
    assert!(map.update(&grid, &lenient, &[210], &mut out), "new parameters: whole");
    assert_eq!(map.traversable().to_bools(), computed(&lenient));
}

/// [`TraversabilityMap::most_changes_updated`] changes are followed cell by cell (not whole);
/// one more and the map is computed whole.
#[test]
fn the_change_limit_is_where_the_map_is_computed_whole() {
    let grid = half_grey_grid();
    let params = TraversabilityParams { p_free: 0.25, clearance_m: 0.1 };
    let most = TraversabilityMap::most_changes_updated(grid.counts().len());
    assert!(most > 0 && most < grid.counts().len());
    let mut map = TraversabilityMap::default();
    map.compute(&grid, &params);
    let mut out = Vec::new();
    let changed: Vec<u32> = (0..=most as u32).collect();
    assert!(!map.update(&grid, &params, &changed[..most], &mut out), "{most} changes: cell by cell");
    assert!(map.update(&grid, &params, &changed, &mut out), "{} changes: whole", most + 1);
}
