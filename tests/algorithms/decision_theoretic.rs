//! The decision-theoretic strategy (`dt`, Holz et al. 2010, sec. 3.2): the information gain of
//! simulated scans on hand-built maps, the utility trade-off between gain and path length, and
//! whole trials on the Stage cave.

use explore::config::{TrialConfig, TrialFile};
use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{
    CellCounts, GridGeometry, ReachabilityMap, ReflectionGrid, TraversabilityMap, TraversabilityParams,
    extract_frontiers, traverse_segment,
};
use explore::message::{GoalReason, Termination};
use explore::nodes::LaserConfig;
use explore::runtime::{TrialResult, TrialSetup, run_trial};
use explore::strategy::{
    DecisionTheoretic, DecisionTheoreticParams, ExplorationView, GainScratch, ScanSimulator, Strategy,
    expected_information_gain, simulate_scan_gain,
};
use explore::world::{FreeRule, resolve_world};
use rand::SeedableRng;
use std::f64::consts::LN_2;
use std::ops::ControlFlow;
use std::sync::Arc;

const FREE: CellCounts = CellCounts { hits: 0, misses: 4 };
const WALL: CellCounts = CellCounts { hits: 4, misses: 0 };

/// A `width × height` grid of 5 cm cells at the origin, every cell set by `cell(x, y)`.
fn grid_of(width: u32, height: u32, cell: impl Fn(u32, u32) -> CellCounts) -> ReflectionGrid {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, width, height);
    let mut grid = ReflectionGrid::new(geometry);
    for y in 0..height {
        for x in 0..width {
            grid.set((y * width + x) as usize, cell(x, y));
        }
    }
    grid
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn a_scan_into_fully_known_space_gains_nothing() {
    // A 4 m × 3 m room, walls around, a pillar inside; every cell observed with p = 0 or 1.
    let room = grid_of(80, 60, |x, y| {
        let pillar = (30..40).contains(&x) && (20..30).contains(&y);
        if x == 0 || y == 0 || x == 79 || y == 59 || pillar { WALL } else { FREE }
    });
    let sensor = LaserConfig::default();
    let mut scratch = GainScratch::new();
    let mut simulator = ScanSimulator::new(&room, &mut scratch);
    for k in 0..12 {
        let pose = Pose2::new(0.3 + 0.3 * k as f64, 0.2 + 0.2 * k as f64, 0.55 * k as f64);
        assert_eq!(simulator.expected_information_gain(pose, &sensor), 0.0, "pose {pose:?}");
    }
}

#[test]
fn a_scan_into_unknown_space_gains_at_most_ln2_per_covered_cell() {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 400, 400);
    let grid = ReflectionGrid::new(geometry);
    let sensor = LaserConfig::default();
    let pose = Pose2::new(10.02, 9.97, 1.1);
    let mut scratch = GainScratch::new();
    let gain = expected_information_gain(&grid, pose, &sensor, &mut scratch);
    let mut covered = vec![false; geometry.len()];
    for i in 0..sensor.beam_count {
        let a = pose.theta_rad + sensor.angle_min_rad() + i as f64 * sensor.angle_increment_rad();
        let end =
            WorldPoint::new(pose.x_m + sensor.range_max_m * a.cos(), pose.y_m + sensor.range_max_m * a.sin());
        traverse_segment(&geometry, pose.position(), end, |c| {
            covered[geometry.flat_index(c.cell).expect("the scan stays inside")] = true;
            ControlFlow::Continue(())
        });
    }
    let distinct = covered.iter().filter(|&&c| c).count();
    assert!(gain > 0.0);
    assert!(gain <= distinct as f64 * LN_2 * (1.0 + 1e-12), "{gain} > {distinct} · ln 2");
    // Every covered cell is unknown and ends with p = 0: the bound is reached.
    assert!(close(gain, distinct as f64 * LN_2), "{gain} vs {distinct} · ln 2");
}

#[test]
fn a_single_beam_through_k_unknown_cells_gains_k_ln2() {
    // One row of 5 cm cells: free, then 7 unknown cells (x = 3..=9), then free to the range max.
    let grid = grid_of(200, 1, |x, _| if (3..10).contains(&x) { CellCounts::default() } else { FREE });
    let one_beam = LaserConfig { beam_count: 1, fov_deg: 0.0, range_max_m: 8.0, range_noise_sigma_m: 0.0 };
    let mut scratch = GainScratch::new();
    let gain = simulate_scan_gain(&grid, Pose2::new(0.025, 0.025, 0.0), &one_beam, &mut scratch);
    assert_eq!(gain.unknown_cells, 7);
    assert!(close(gain.gain_nats, 7.0 * LN_2), "{gain:?}");
    // A wall at x = 6 stops the beam: only x = 3..=5 are observed.
    let walled = grid_of(200, 1, |x, _| match x {
        6 => WALL,
        3..10 => CellCounts::default(),
        _ => FREE,
    });
    let gain = simulate_scan_gain(&walled, Pose2::new(0.025, 0.025, 0.0), &one_beam, &mut scratch);
    assert!(close(gain.gain_nats, 3.0 * LN_2), "{gain:?}");
}

/// A 20 m × 4 m hall, all known, with a small unknown patch A (0.5 m square) 1.5 m from the robot
/// and a large unknown region B (the hall's last 7 m) 8 m away. B offers far more information,
/// A is much closer: λ = 0 must go for B, a large λ for A.
struct Hall {
    grid: ReflectionGrid,
    traversability: TraversabilityMap,
    reachability: ReachabilityMap,
    frontiers: Vec<u32>,
    robot_flat: usize,
    pose: Pose2,
}

const HALL_W: u32 = 400;
const HALL_H: u32 = 80;

fn in_a(x: u32, y: u32) -> bool {
    (60..70).contains(&x) && (35..45).contains(&y)
}

fn in_b(x: u32, y: u32) -> bool {
    (260..HALL_W - 1).contains(&x) && (1..HALL_H - 1).contains(&y)
}

fn hall() -> Hall {
    let grid = grid_of(HALL_W, HALL_H, |x, y| {
        if x == 0 || y == 0 || x == HALL_W - 1 || y == HALL_H - 1 {
            WALL
        } else if in_a(x, y) || in_b(x, y) {
            CellCounts::default()
        } else {
            FREE
        }
    });
    let mut traversability = TraversabilityMap::default();
    traversability.compute(&grid, &TraversabilityParams::default());
    let pose = Pose2::new(5.025, 2.025, std::f64::consts::PI);
    let robot_flat = (40 * HALL_W + 100) as usize;
    assert!(traversability.is_traversable(robot_flat));
    let mut reachability = ReachabilityMap::default();
    reachability.compute(HALL_W as usize, HALL_H as usize, traversability.traversable(), robot_flat);
    let mut frontiers = Vec::new();
    extract_frontiers(&grid, &traversability, &reachability, &mut frontiers);
    Hall { grid, traversability, reachability, frontiers, robot_flat, pose }
}

fn choose(hall: &Hall, lambda_per_m: f64, seed: u64) -> (u32, explore::strategy::DtDecision) {
    let choose_with = |prune: bool| {
        let view = ExplorationView {
            grid: &hall.grid,
            traversability: &hall.traversability,
            reachability: &hall.reachability,
            frontiers: &hall.frontiers,
            robot_flat: hall.robot_flat,
            pose_in_map: hall.pose,
        };
        let mut dt = DecisionTheoretic::new(DecisionTheoreticParams { lambda_per_m, ..Default::default() })
            .with_pruning(prune);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let choice = dt.select_goal(&view, GoalReason::NewGoal, &mut rng).expect("frontiers exist");
        assert_eq!(choice.reason, GoalReason::NewGoal);
        (choice.flat, dt.last_decision())
    };
    let (flat, decision) = choose_with(true);
    // Skipping candidates by their gain bound never changes the choice.
    let (exhaustive_flat, exhaustive) = choose_with(false);
    assert_eq!(exhaustive.scored, exhaustive.candidates);
    assert_eq!((flat, decision.best), (exhaustive_flat, exhaustive.best), "λ = {lambda_per_m}");
    (flat, decision)
}

#[test]
fn the_choice_flips_from_the_bigger_gain_to_the_nearer_frontier_as_lambda_grows() {
    let hall = hall();
    let near_a = |flat: u32| {
        let (x, y) = (flat % HALL_W, flat / HALL_W);
        // Within the 1 m sampling radius (20 cells) of the patch.
        (38..92).contains(&x) && (13..67).contains(&y)
    };
    let near_b = |flat: u32| (flat % HALL_W) >= 239;
    assert!(hall.frontiers.iter().any(|&f| near_a(f)) && hall.frontiers.iter().any(|&f| near_b(f)));

    let (far, d0) = choose(&hall, 0.0, 1);
    let best = d0.best.expect("a candidate wins");
    assert!(near_b(far), "λ = 0 must pick the large region: {d0:?}");
    assert!(best.gain_nats > 100.0 * LN_2, "more than all of patch A could give: {best:?}");
    assert!(best.path_length_m > 6.0, "{best:?}");
    assert!(hall.traversability.is_traversable(far as usize) && hall.reachability.is_reachable(far as usize));

    let (near, d5) = choose(&hall, 5.0, 1);
    let best = d5.best.expect("a candidate wins");
    assert!(near_a(near), "λ = 5 /m must pick the near patch: {d5:?}");
    assert!(best.gain_nats <= 100.0 * LN_2 + 1e-9, "only patch A's cells: {best:?}");
    assert!(best.path_length_m < 3.0, "{best:?}");
    assert_eq!(d5.candidates, DecisionTheoreticParams::default().samples);

    // The default λ = 0.2 /m still prefers B's thousands of cells to A's hundred.
    assert!(near_b(choose(&hall, 0.2, 1).0));
    // Same inputs, same generator state: the same decision.
    assert_eq!(choose(&hall, 0.0, 1), (far, d0));
    assert_eq!(choose(&hall, 5.0, 1), (near, d5));
}

#[test]
fn without_candidates_it_falls_back_to_the_closest_frontier() {
    let hall = hall();
    let view = ExplorationView {
        grid: &hall.grid,
        traversability: &hall.traversability,
        reachability: &hall.reachability,
        frontiers: &hall.frontiers,
        robot_flat: hall.robot_flat,
        pose_in_map: hall.pose,
    };
    // Zero samples requested: no candidate is drawn.
    let mut dt = DecisionTheoretic::new(DecisionTheoreticParams { samples: 0, ..Default::default() });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let choice = dt.select_goal(&view, GoalReason::Replan, &mut rng).expect("frontiers exist");
    assert_eq!(Some(choice.flat), explore::strategy::closest_of(&view, hall.frontiers.iter().copied()));
    assert_eq!(choice.reason, GoalReason::Replan);
    assert_eq!(dt.last_decision().best, None);
}

/// On real partial maps (the cave after a short closest-frontier run), skipping candidates by
/// their gain bound picks exactly what scoring all of them picks.
#[test]
fn pruning_never_changes_the_choice_on_partial_cave_maps() {
    let spec = resolve_world("cave", FreeRule::MapServer).expect("cave is built in");
    let start = spec.start.expect("cave has a start pose");
    let world = Arc::new(spec.world);
    for (cap_s, seed) in [(15.0, 1u64), (40.0, 2), (80.0, 3)] {
        let mut file = TrialFile::default();
        file.trial.sim_time_cap_s = Some(cap_s);
        let config = TrialConfig::resolve(&file).expect("config resolves");
        let setup = TrialSetup::new(world.clone(), start, &config).expect("start is free");
        let r = run_trial(&config, &setup, |_| {});
        let grid = r.final_map;
        let pose = r.trajectory.last().expect("ticks ran").pose_in_map;
        let g = *grid.geometry();
        let robot_flat = g.flat_index(g.cell_of(pose.position())).expect("robot in the map");
        let mut traversability = TraversabilityMap::default();
        traversability.compute(&grid, &TraversabilityParams::default());
        let mut passable = traversability.traversable().to_bools();
        passable[robot_flat] = true;
        let mut reachability = ReachabilityMap::default();
        reachability.compute(g.width as usize, g.height as usize, &passable, robot_flat);
        let mut frontiers = Vec::new();
        extract_frontiers(&grid, &traversability, &reachability, &mut frontiers);
        assert!(!frontiers.is_empty(), "cap {cap_s} s: still exploring");
        let view = ExplorationView {
            grid: &grid,
            traversability: &traversability,
            reachability: &reachability,
            frontiers: &frontiers,
            robot_flat,
            pose_in_map: pose,
        };
        let params = DecisionTheoreticParams { samples: 200, ..Default::default() };
        let decide = |prune: bool| {
            let mut dt = DecisionTheoretic::new(params).with_pruning(prune);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let choice = dt.select_goal(&view, GoalReason::NewGoal, &mut rng).expect("frontiers exist");
            (choice, dt.last_decision())
        };
        let ((pruned, p), (all, a)) = (decide(true), decide(false));
        assert_eq!(pruned, all, "cap {cap_s} s");
        assert_eq!(p.best, a.best, "cap {cap_s} s");
        assert!(p.best.is_some() && p.scored <= a.scored && a.scored == a.candidates, "{p:?} / {a:?}");
    }
}

fn cave_dt_trial(seed: u64, samples: Option<usize>) -> TrialResult {
    let mut file = TrialFile::default();
    file.trial.seed = Some(seed);
    file.trial.strategy = Some("dt".into());
    file.dt.samples = samples;
    let config = TrialConfig::resolve(&file).expect("dt config resolves");
    let spec = resolve_world("cave", FreeRule::MapServer).expect("cave is built in");
    let start = spec.start.expect("cave has a start pose");
    let setup = TrialSetup::new(Arc::new(spec.world), start, &config).expect("start is free");
    run_trial(&config, &setup, |_| {})
}

#[test]
fn dt_explores_the_cave_fully() {
    let r = cave_dt_trial(1, None);
    let s = &r.summary;
    assert_eq!(s.strategy, "dt");
    assert_eq!(s.termination, Termination::NoFrontier, "{s:?}");
    assert!(s.coverage >= 0.97, "coverage {}", s.coverage);
    assert!((30.0..200.0).contains(&s.path_length_m), "path length {}", s.path_length_m);
    assert!(s.goals > 3);
}

#[test]
fn dt_with_the_same_seed_repeats_itself() {
    let a = cave_dt_trial(3, Some(100));
    let b = cave_dt_trial(3, Some(100));
    assert_eq!(a.summary.trajectory_sha256, b.summary.trajectory_sha256, "same seed, different trajectory");
    assert_eq!(a.summary.path_length_m, b.summary.path_length_m);
    assert_eq!(a.goals, b.goals);
}
