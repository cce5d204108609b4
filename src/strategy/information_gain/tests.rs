//! Tests of the simulated scan's expected information gain (Holz et al. 2010, sec. 3.2): against
//! hand-computed values, a real integration of the scan, and a reference simulation.

use super::*;
use crate::geometry::{LaserConfig, Pose2, WorldPoint};
use crate::grid::{CellCounts, GridGeometry, ReflectionGrid, traverse_segment};
use crate::mapping::integrate_scan;
use crate::message::Scan;
use rand::{Rng, SeedableRng};
use std::f64::consts::LN_2;
use std::ops::ControlFlow;

/// A grid (origin 0) from an ASCII picture, first line the top row: `#` occupied (5 hits),
/// `.` free (5 misses), `?` unknown.
fn grid_from_picture(rows: &[&str], resolution_m: f64) -> ReflectionGrid {
    let (width, height) = (rows[0].len() as u32, rows.len() as u32);
    let mut grid =
        ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), resolution_m, width, height));
    for (row, line) in rows.iter().enumerate() {
        let y = height as usize - 1 - row;
        for (x, c) in line.bytes().enumerate() {
            let counts = match c {
                b'#' => CellCounts { hits: 5, misses: 0 },
                b'.' => CellCounts { hits: 0, misses: 5 },
                _ => CellCounts::default(),
            };
            grid.set(y * width as usize + x, counts);
        }
    }
    grid
}

fn single_beam() -> LaserConfig {
    LaserConfig { beam_count: 1, fov_deg: 0.0, range_max_m: 8.0, range_noise_sigma_m: 0.0 }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn entropy_values() {
    assert_eq!(binary_entropy_nats(0.0), 0.0);
    assert_eq!(binary_entropy_nats(1.0), 0.0);
    assert!(close(binary_entropy_nats(0.5), LN_2));
    assert_eq!(cell_entropy_nats(CellCounts::default()), LN_2);
    assert_eq!(cell_entropy_nats(CellCounts { hits: 0, misses: 3 }), 0.0);
    assert_eq!(cell_entropy_nats(CellCounts { hits: 3, misses: 0 }), 0.0);
    // p = 1/4: −(¼ ln ¼ + ¾ ln ¾) = 0.5623351446188083.
    assert!(close(cell_entropy_nats(CellCounts { hits: 1, misses: 3 }), 0.562_335_144_618_808_3));
}

/// A single beam through 5 unknown cells into known free space: exactly 5 ln 2.
#[test]
fn single_beam_through_unknown_cells_gains_k_ln2() {
    // Row 1 (the middle one): robot at x = 0, unknown x = 2..=6, free beyond; 1 m cells.
    let g = grid_from_picture(&["############", "..?????.....", "############"], 1.0);
    let mut scratch = GainScratch::new();
    let pose = Pose2::new(0.5, 1.5, 0.0);
    let gain = simulate_scan_gain(&g, pose, &single_beam(), &mut scratch);
    assert_eq!(gain.unknown_cells, 5);
    assert_eq!(gain.uncertain_cells, 0);
    assert!(close(gain.gain_nats, 5.0 * LN_2), "{gain:?}");
    // Facing the other way the beam leaves the grid at once: nothing to gain.
    let back = expected_information_gain(
        &g,
        Pose2::new(0.5, 1.5, std::f64::consts::PI),
        &single_beam(),
        &mut scratch,
    );
    assert_eq!(back, 0.0);
}

/// The beam stops at the first obstacle (p > 0.5): cells behind it do not count; uncertain
/// cells gain what their new counts give (hand-computed).
#[test]
fn beam_stops_at_obstacles_and_uncertain_cells_gain_their_entropy_change() {
    let mut g = grid_from_picture(&["..??.?????"], 1.0);
    // (4, 0): p = 1/4, gets a miss → 1/5; (5, 0): p = 3/4 obstacle, gets the hit → 4/5.
    g.set(4, CellCounts { hits: 1, misses: 3 });
    g.set(5, CellCounts { hits: 3, misses: 1 });
    let mut scratch = GainScratch::new();
    let gain = simulate_scan_gain(&g, Pose2::new(0.5, 0.5, 0.0), &single_beam(), &mut scratch);
    // H(1/4) − H(1/5) = 0.5623351446188083 − 0.5004024235381879; H(3/4) − H(4/5) the same.
    let uncertain = 2.0 * (0.562_335_144_618_808_3 - 0.500_402_423_538_187_9);
    assert_eq!(gain.unknown_cells, 2, "x = 2, 3; x = 6..9 lie behind the obstacle");
    assert_eq!(gain.uncertain_cells, 2);
    assert!(close(gain.gain_nats, 2.0 * LN_2 + uncertain), "{gain:?}");
    // An observed p = 0.5 cell is no obstacle: the beam passes and makes it p = 1/3.
    g.set(5, CellCounts { hits: 1, misses: 1 });
    let gain = simulate_scan_gain(&g, Pose2::new(0.5, 0.5, 0.0), &single_beam(), &mut scratch);
    assert_eq!(gain.unknown_cells, 5, "x = 2, 3, 6, 7, 8 (the range maximum ends in x = 8)");
    let h_third = binary_entropy_nats(1.0 / 3.0);
    assert!(close(
        gain.gain_nats,
        5.0 * LN_2 + (0.562_335_144_618_808_3 - 0.500_402_423_538_187_9) + LN_2 - h_third
    ));
}

/// Cells touched by several beams accumulate several counts.
#[test]
fn repeated_touches_accumulate() {
    let mut g = grid_from_picture(&["...", "...", "..."], 1.0);
    g.set(4, CellCounts { hits: 1, misses: 1 });
    // Three beams over 2°, all through the centre cell first (the sensor sits in it).
    let sensor = LaserConfig { beam_count: 3, fov_deg: 2.0, range_max_m: 1.2, range_noise_sigma_m: 0.0 };
    let mut scratch = GainScratch::new();
    let gain = simulate_scan_gain(&g, Pose2::new(1.5, 1.5, 0.0), &sensor, &mut scratch);
    assert_eq!(gain.uncertain_cells, 1);
    // (1, 1) gets 3 misses: p = 1/5.
    assert!(close(gain.gain_nats, LN_2 - 0.500_402_423_538_187_9), "{gain:?}");
}

#[test]
fn fully_known_space_gains_nothing() {
    // Every cell observed with p = 0 or p = 1, a room with walls and an obstacle inside.
    #[rustfmt::skip]
    let room = grid_from_picture(&[
        "##########",
        "#........#",
        "#...##...#",
        "#........#",
        "##########",
    ], 0.25);
    let mut scratch = GainScratch::new();
    let sensor = LaserConfig::default();
    for k in 0..16 {
        let pose = Pose2::new(0.4 + 0.1 * k as f64, 0.35 + 0.03 * k as f64, 0.4 * k as f64);
        assert_eq!(expected_information_gain(&room, pose, &sensor, &mut scratch), 0.0, "pose {pose:?}");
    }
}

#[test]
fn fully_unknown_space_gains_ln2_per_distinct_cell() {
    let geometry = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 200, 200);
    let grid = ReflectionGrid::new(geometry);
    let sensor = LaserConfig::default();
    let mut scratch = GainScratch::new();
    let pose = Pose2::new(0.013, -0.021, 0.3);
    let gain = simulate_scan_gain(&grid, pose, &sensor, &mut scratch);
    // The distinct cells the scan covers, by the generic traversal.
    let mut covered = vec![false; geometry.len()];
    for i in 0..sensor.beam_count {
        let a = pose.theta_rad + sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad();
        let end = WorldPoint::new(pose.x_m + 8.0 * a.cos(), pose.y_m + 8.0 * a.sin());
        traverse_segment(&geometry, pose.position(), end, |c| {
            if let Some(f) = geometry.flat_index(c.cell) {
                covered[f] = true;
            }
            ControlFlow::Continue(())
        });
    }
    let distinct = covered.iter().filter(|&&c| c).count();
    assert!(gain.gain_nats > 0.0);
    assert!(gain.gain_nats <= distinct as f64 * LN_2 + 1e-9);
    assert_eq!(gain.unknown_cells, distinct);
    assert!(close(gain.gain_nats, distinct as f64 * LN_2));
}

/// Without obstacles, the simulated gain is exactly the entropy drop of really integrating an
/// all-`+inf` scan (the crate's ray model), on a map of mixed counts.
#[test]
fn matches_a_real_integration_of_a_max_range_scan() {
    let geometry = GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.05, 300, 260);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut grid = ReflectionGrid::new(geometry);
    for flat in 0..geometry.len() {
        let counts = match rng.random_range(0..4) {
            0 => CellCounts::default(),
            1 => CellCounts { hits: 0, misses: rng.random_range(1..5) },
            // p ≤ 0.5: never an obstacle, so no beam stops.
            _ => {
                let hits = rng.random_range(1..4);
                CellCounts { hits, misses: hits + rng.random_range(0..4) }
            }
        };
        grid.set(flat, counts);
    }
    let sensor = LaserConfig::default();
    let mut scratch = GainScratch::new();
    // Origins off cell corners: at a corner which neighbour comes first is up to rounding,
    // and this traversal's fixed point rounds differently from `integrate_beam`'s floats.
    for pose in [Pose2::new(6.31, 4.47, 0.2), Pose2::new(0.213, -1.787, 1.0), Pose2::new(12.012, 8.993, -2.5)]
    {
        let gain = expected_information_gain(&grid, pose, &sensor, &mut scratch);
        let mut after = grid.clone();
        let scan = Scan {
            tick: 0,
            angle_min_rad: sensor.angle_min_rad(),
            angle_increment_rad: sensor.angle_increment_rad(),
            range_max_m: sensor.range_max_m as f32,
            ranges_m: vec![f32::INFINITY; sensor.beam_count],
        };
        integrate_scan(&mut after, pose, &scan, |_| {});
        let expected = map_entropy_nats(&grid) - map_entropy_nats(&after);
        assert!(gain > 0.0);
        assert!((gain - expected).abs() < 1e-6, "pose {pose:?}: {gain} vs {expected}");
    }
}

/// The entropy drop of a reference simulation of the scan: the generic traversal, counts
/// added with `ReflectionGrid::set`, the whole grid's entropy before and after.
fn reference_gain(grid: &ReflectionGrid, pose: Pose2, sensor: &LaserConfig) -> f64 {
    let geometry = *grid.geometry();
    let mut after = grid.clone();
    for i in 0..sensor.beam_count {
        let a = pose.theta_rad + (sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad());
        let r = f64::from(sensor.range_max_m as f32);
        let end = WorldPoint::new(pose.x_m + r * a.cos(), pose.y_m + r * a.sin());
        traverse_segment(&geometry, pose.position(), end, |c| {
            let Some(f) = geometry.flat_index(c.cell) else { return ControlFlow::Break(()) };
            let now = grid.get(f);
            let seen = after.get(f);
            if now.hits > now.misses {
                after.set(f, CellCounts { hits: seen.hits + 1, ..seen });
                ControlFlow::Break(())
            } else {
                after.set(f, CellCounts { misses: seen.misses + 1, ..seen });
                ControlFlow::Continue(())
            }
        });
    }
    map_entropy_nats(grid) - map_entropy_nats(&after)
}

/// A grid of random cells: obstacles (certain and not), uncertain free cells, unknown and
/// free cells, in proportions `weights` = (obstacle, uncertain, unknown, free), and a large
/// certain-free block (where beams jump) if `free_block`.
fn random_grid(seed: u64, weights: [u32; 4], free_block: bool) -> ReflectionGrid {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 240, 200);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut grid = ReflectionGrid::new(geometry);
    let total: u32 = weights.iter().sum();
    for flat in 0..geometry.len() {
        let (x, y) = (flat % 240, flat / 240);
        let r = rng.random_range(0..total);
        let counts = if free_block && (40..200).contains(&x) && (40..160).contains(&y) {
            CellCounts { hits: 0, misses: 2 }
        } else if r < weights[0] {
            if rng.random_bool(0.5) {
                CellCounts { hits: 3, misses: 0 }
            } else {
                CellCounts { hits: 3, misses: 1 }
            }
        } else if r < weights[0] + weights[1] {
            let hits = rng.random_range(1..3);
            CellCounts { hits, misses: hits + rng.random_range(0..3) }
        } else if r < weights[0] + weights[1] + weights[2] {
            CellCounts::default()
        } else {
            CellCounts { hits: 0, misses: rng.random_range(1..4) }
        };
        grid.set(flat, counts);
    }
    grid
}

/// A pose in the grid whose cell is no obstacle.
fn free_pose(grid: &ReflectionGrid, rng: &mut rand_chacha::ChaCha8Rng) -> Pose2 {
    let geometry = grid.geometry();
    loop {
        let pose =
            Pose2::new(rng.random_range(0.3..11.7), rng.random_range(0.3..9.7), rng.random_range(-3.2..3.2));
        let at = grid.get(geometry.flat_index(geometry.cell_of(pose.position())).unwrap());
        if at.hits <= at.misses {
            return pose;
        }
    }
}

/// With obstacles (and jumps over free space), the gain equals the entropy drop of the
/// reference simulation; the bound holds; one simulator serves many poses, across the wrap
/// of its scan stamp.
#[test]
fn matches_a_reference_simulation_with_obstacles() {
    let sensor = LaserConfig::default();
    let narrow = LaserConfig { beam_count: 31, fov_deg: 60.0, ..LaserConfig::default() };
    let all_round =
        LaserConfig { beam_count: 360, fov_deg: 359.0, range_max_m: 3.0, ..LaserConfig::default() };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for (seed, weights, block) in
        [(1, [1, 2, 18, 19], false), (2, [1, 1, 4, 60], true), (3, [0, 0, 1, 3], true)]
    {
        let grid = random_grid(seed, weights, block);
        let mut scratch = GainScratch::new();
        for k in 0..4 {
            let pose = free_pose(&grid, &mut rng);
            for s in [&sensor, &narrow, &all_round] {
                let gain = simulate_scan_gain(&grid, pose, s, &mut scratch);
                let expected = reference_gain(&grid, pose, s);
                assert!(gain.gain_nats > 0.0, "grid {seed} pose {k}: {gain:?}");
                assert!(
                    (gain.gain_nats - expected).abs() < 1e-6,
                    "grid {seed} pose {k}: {gain:?} vs {expected}"
                );
            }
        }
        // 300 poses on one simulator (the stamp wraps after 255 scans) against fresh ones,
        // and the bound.
        let mut fresh = GainScratch::new();
        let mut reused = GainScratch::new();
        let mut simulator = ScanSimulator::new(&grid, &mut reused);
        for _ in 0..300 {
            let pose = free_pose(&grid, &mut rng);
            let s = [&sensor, &narrow, &all_round][rng.random_range(0..3)];
            let gain = simulator.scan_gain(pose, s);
            assert_eq!(gain, simulate_scan_gain(&grid, pose, s, &mut fresh), "pose {pose:?}");
            assert!(simulator.gain_upper_bound(pose, s) >= gain.gain_nats, "pose {pose:?}");
        }
    }
}

/// `scan_gain_if` gives up half-way only when told the bound is not worth it, and otherwise
/// returns the exact gain; the bound it checks is at least the final gain.
#[test]
fn scan_gain_if_gives_up_only_below_the_threshold() {
    let grid = random_grid(5, [1, 2, 18, 19], true);
    let sensor = LaserConfig::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut scratch = GainScratch::new();
    let mut simulator = ScanSimulator::new(&grid, &mut scratch);
    for _ in 0..20 {
        let pose = free_pose(&grid, &mut rng);
        let exact = simulator.scan_gain(pose, &sensor);
        assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| true), Some(exact));
        assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| false), None);
        let checked = std::cell::Cell::new(f64::NAN);
        let worth = |bound: f64| {
            checked.set(bound);
            bound >= exact.gain_nats
        };
        assert_eq!(simulator.scan_gain_if(pose, &sensor, worth), Some(exact), "pose {pose:?}");
        assert!(checked.get() >= exact.gain_nats, "half-way bound {} < {exact:?}", checked.get());
        // After giving up, the next scan is still exact.
        assert_eq!(simulator.scan_gain_if(pose, &sensor, |_| false), None);
        assert_eq!(simulator.scan_gain(pose, &sensor), exact);
    }
}

#[test]
fn sensor_outside_the_grid_sees_the_grid_from_outside() {
    let grid = grid_from_picture(&["????"], 1.0);
    let mut scratch = GainScratch::new();
    let gain = simulate_scan_gain(&grid, Pose2::new(-2.5, 0.5, 0.0), &single_beam(), &mut scratch);
    assert_eq!(gain.unknown_cells, 4);
    assert_eq!(
        simulate_scan_gain(&grid, Pose2::new(f64::NAN, 0.5, 0.0), &single_beam(), &mut scratch).gain_nats,
        0.0
    );
}
