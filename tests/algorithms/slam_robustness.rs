//! SLAM robustness on the generated floor plans (issue 4's hard cases): a long corridor, a
//! corridor ring whose loop closure matters, identical rooms, a wedged robot, and a start that
//! sees nothing.

use explore::config::{TrialConfig, TrialFile};
use explore::geometry::{Pose2, WorldPoint};
use explore::grid::CellCounts;
use explore::grid::{GridGeometry, ReflectionGrid};
use explore::mapping::MapReplica;
use explore::message::{
    CellUpdate, ExplorerState, ExplorerStatus, MapUpdate, Path, PoseEstimate, Termination, TrialState,
};
use explore::nodes::{
    DriveConfig, DriveNode, ExplorerConfig, ExplorerNode, LaserConfig, LocalizationConfig, LocalizationNode,
    MapConfig, OdometryNoise, STUCK_TIME_S, SensorNode,
};
use explore::runtime::{NodeCounters, TrialRecord, TrialSetup, run_trial};
use explore::slam::{OdometryModel, SlamConfig, SlamStats};
use explore::world::{FreeRule, World, resolve_world};
use std::sync::Arc;

const DT_S: f64 = 0.1;
const SEED: u64 = 3;

pub(super) fn generated(name: &str) -> (Arc<World>, Pose2) {
    let spec = resolve_world(name, FreeRule::MapServer).expect("generated world");
    (Arc::new(spec.world), spec.start.expect("start pose"))
}

/// The free run of cells through `from` along +`step` / -`step` (cell offsets): its two ends'
/// centres, walking from `from` while the world stays free.
pub(super) fn free_run(world: &World, from: WorldPoint, (dx, dy): (i32, i32)) -> (WorldPoint, WorldPoint) {
    let g = world.geometry();
    let start = g.cell_of(from);
    let walk = |sign: i32| {
        let mut c = start;
        loop {
            let next = c.offset(sign * dx, sign * dy);
            if !world.is_free_point(g.center_of(next)) {
                return g.center_of(c);
            }
            c = next;
        }
    };
    (walk(-1), walk(1))
}

/// The first free point met walking from `from` along `(dx, dy)` (cell offsets).
fn first_free(world: &World, from: WorldPoint, (dx, dy): (i32, i32)) -> WorldPoint {
    let g = world.geometry();
    let mut c = g.cell_of(from);
    while !world.is_free_point(g.center_of(c)) {
        c = c.offset(dx, dy);
    }
    g.center_of(c)
}

fn midpoint(a: WorldPoint, b: WorldPoint) -> WorldPoint {
    WorldPoint::new((a.x_m + b.x_m) / 2.0, (a.y_m + b.y_m) / 2.0)
}

/// The localization config of a trial on `noise`: the estimator's odometry model counts the bias
/// as noise, as `[odometry]` resolves it.
pub(super) fn localization_config(noise: &OdometryNoise, loop_closure: bool) -> LocalizationConfig {
    let mut slam = SlamConfig {
        odometry_model: OdometryModel {
            translation_sigma_frac: noise.translation_sigma_frac.hypot(noise.translation_bias_frac),
            rotation_sigma_rad_per_m: noise.rotation_sigma_rad_per_m.hypot(noise.rotation_bias_rad_per_m),
            rotation_sigma_frac: noise.rotation_sigma_frac,
        },
        ..SlamConfig::default()
    };
    slam.loop_closure.enabled = loop_closure;
    LocalizationConfig { beam_count: 181, slam, ..LocalizationConfig::default() }
}

/// What a drive along a fixed path left: per tick the truth, the estimate and odometry, and the
/// localization node's end state.
pub(super) struct Drive {
    pub(super) truth: Vec<Pose2>,
    pub(super) estimate: Vec<Pose2>,
    pub(super) odometry: Vec<Pose2>,
    pub(super) stats: SlamStats,
    node_grid: ReflectionGrid,
    replica_grid: ReflectionGrid,
    rebased_insertions: u64,
}

/// Drives `waypoints` from `start` with `DriveNode` + `SensorNode` + `LocalizationNode` in a loop,
/// the path follower steering on the SLAM estimate, for at most `max_ticks` or until the follower
/// has stood still for 2 s at the end of the path. A `MapReplica` with history follows every
/// `MapUpdate` the localization node published.
pub(super) fn drive_path(
    world: &Arc<World>,
    start: Pose2,
    legs: &[Vec<WorldPoint>],
    drive_config: DriveConfig,
    localization: &LocalizationConfig,
    max_ticks: u64,
) -> Drive {
    drive_path_with_laser(world, start, legs, drive_config, LaserConfig::default(), localization, max_ticks)
}

/// [`drive_path`] with another laser than the default.
pub(super) fn drive_path_with_laser(
    world: &Arc<World>,
    start: Pose2,
    legs: &[Vec<WorldPoint>],
    drive_config: DriveConfig,
    laser: LaserConfig,
    localization: &LocalizationConfig,
    max_ticks: u64,
) -> Drive {
    let g = world.geometry();
    let geometry = MapConfig::default().geometry_for(g.origin, g.max_corner());
    let mut sensor = SensorNode::new(laser, world.clone(), SEED);
    let mut drive = DriveNode::new(drive_config, DT_S, world, start, SEED);
    let mut node = LocalizationNode::new(localization, geometry);
    let mut replica = MapReplica::new(ReflectionGrid::new(geometry), true);
    let paths: Vec<Path> = legs
        .iter()
        .zip(1u32..)
        .map(|(corners, revision)| Path { tick: 0, revision, waypoints_in_map: densify(corners, 0.05) })
        .collect();
    let mut leg = 0;
    let mut send = true;
    let (mut true_pose, mut odometry) = drive.initial_outputs();
    let mut out = Drive {
        truth: Vec::new(),
        estimate: Vec::new(),
        odometry: Vec::new(),
        stats: SlamStats::default(),
        node_grid: ReflectionGrid::new(geometry),
        replica_grid: ReflectionGrid::new(geometry),
        rebased_insertions: 0,
    };
    let mut still_ticks = 0;
    for tick in 0..max_ticks {
        let scan = sensor.step(&true_pose);
        let loc = node.step(&scan, &odometry, &true_pose);
        out.rebased_insertions += replica.apply(&loc.map_update, |_| {}).rebased;
        out.truth.push(true_pose.true_pose_in_world);
        out.estimate.push(loc.estimate.pose_in_map);
        out.odometry.push(odometry.pose_in_odom);
        let status = ExplorerStatus {
            tick,
            state: ExplorerState::Exploring,
            goal_revision: leg as u32 + 1,
            frontier_cells: 0,
        };
        let moved = drive.step(&loc.estimate, &status, if send { paths.get(leg) } else { None });
        send = false;
        let speed_m_s = moved.command.linear_m_s.abs() + moved.command.angular_rad_s.abs();
        still_ticks = if tick > 10 && speed_m_s < 1e-6 { still_ticks + 1 } else { 0 };
        true_pose = moved.true_pose;
        odometry = moved.odometry;
        if still_ticks > 20 {
            leg += 1;
            if leg >= paths.len() {
                break;
            }
            send = true;
            still_ticks = 0;
        }
    }
    out.stats = node.stats().slam.expect("slam stats");
    out.node_grid = node.grid().expect("the node keeps its grid").clone();
    out.replica_grid = replica.into_grid();
    out
}

/// The polyline through `corners` with a waypoint every `spacing_m` at most, as the explorer's
/// paths have one per cell (the follower's carrot is the first waypoint a look-ahead away).
fn densify(corners: &[WorldPoint], spacing_m: f64) -> Vec<WorldPoint> {
    let mut out: Vec<WorldPoint> = corners.first().copied().into_iter().collect();
    for pair in corners.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let steps = (a.distance_m(b) / spacing_m).ceil().max(1.0) as usize;
        out.extend((1..=steps).map(|i| {
            let f = i as f64 / steps as f64;
            WorldPoint::new(a.x_m + f * (b.x_m - a.x_m), a.y_m + f * (b.y_m - a.y_m))
        }));
    }
    out
}

fn position_error_m(a: Pose2, b: Pose2) -> f64 {
    a.position().distance_m(b.position())
}

fn rmse_m(errors_m: impl Iterator<Item = f64>) -> f64 {
    let (sum_sq, n) = errors_m.fold((0.0, 0usize), |(s, n), e| (s + e * e, n + 1));
    if n == 0 { f64::NAN } else { (sum_sq / n as f64).sqrt() }
}

/// The ring of `gen:loop:1`: the centre lines of its four corridors, from the solid core at the
/// world's centre outwards. Returns (west x, east x, south y, north y).
fn ring_centre_lines(world: &World) -> (f64, f64, f64, f64) {
    let g = world.geometry();
    let centre = WorldPoint::new(g.max_corner().x_m / 2.0, g.max_corner().y_m / 2.0);
    assert!(!world.is_free_point(centre), "the ring's core is solid");
    let corridor = |dir: (i32, i32), along: (i32, i32)| -> f64 {
        // Try a few offsets along the corridor: a door into a room would lengthen the run.
        for k in 0..20 {
            let shift_m = f64::from(k) * 0.5;
            let from = WorldPoint::new(
                centre.x_m + f64::from(along.0) * shift_m,
                centre.y_m + f64::from(along.1) * shift_m,
            );
            let edge = first_free(world, from, dir);
            let (a, b) = free_run(world, edge, dir);
            let width_m = a.distance_m(b) + g.resolution_m;
            if (1.8..=2.3).contains(&width_m) {
                let m = midpoint(a, b);
                return if dir.0 != 0 { m.x_m } else { m.y_m };
            }
        }
        panic!("no 2 m corridor found in direction {dir:?}");
    };
    (corridor((-1, 0), (0, 1)), corridor((1, 0), (0, 1)), corridor((0, -1), (1, 0)), corridor((0, 1), (1, 0)))
}

/// A lap of the ring of `gen:loop:1` from the middle of its south corridor to just short of the start, with a heading bias of 1.5 °/m (six times the
/// default) so that odometry alone drifts by metres.
fn ring_lap(loop_closure: bool) -> (Drive, Pose2) {
    let (world, _) = generated("gen:loop:1");
    let (west_x_m, east_x_m, south_y_m, north_y_m) = ring_centre_lines(&world);
    let mid_x_m = (west_x_m + east_x_m) / 2.0;
    println!(
        "ring centre lines: west x {west_x_m:.2}, east x {east_x_m:.2}, south y {south_y_m:.2}, north y {north_y_m:.2}"
    );
    let start = Pose2::new(mid_x_m, south_y_m, 0.0);
    let lap = vec![
        start.position(),
        WorldPoint::new(east_x_m, south_y_m),
        WorldPoint::new(east_x_m, north_y_m),
        WorldPoint::new(west_x_m, north_y_m),
        WorldPoint::new(west_x_m, south_y_m),
        // Short of the start: the follower arrives at the first time it is near the last waypoint.
        WorldPoint::new(mid_x_m - 0.5, south_y_m),
    ];
    let noise = OdometryNoise { rotation_bias_rad_per_m: 1.5f64.to_radians(), ..OdometryNoise::default() };
    let drive_config = DriveConfig { odometry_noise: noise, ..DriveConfig::default() };
    // Then on past the start and up the east corridor: more chances to close the loop.
    let on = vec![
        WorldPoint::new(mid_x_m - 0.5, south_y_m),
        WorldPoint::new(east_x_m, south_y_m),
        WorldPoint::new(east_x_m, north_y_m - 3.0),
    ];
    let run =
        drive_path(&world, start, &[lap, on], drive_config, &localization_config(&noise, loop_closure), 4000);
    (run, start)
}

#[test]
fn corridor_ring_lap_closes_the_loop() {
    let (on, _) = ring_lap(true);
    let (off, _) = ring_lap(false);
    let report = |name: &str, run: &Drive| {
        let final_error_m =
            position_error_m(*run.estimate.last().expect("ticks"), *run.truth.last().expect("ticks"));
        let odometry_error_m =
            position_error_m(*run.odometry.last().expect("ticks"), *run.truth.last().expect("ticks"));
        let online_ate_m = rmse_m(run.estimate.iter().zip(&run.truth).map(|(e, t)| position_error_m(*e, *t)));
        let optimized_ate_m = rmse_m(run.stats.optimized_trajectory.iter().filter_map(|&(tick, pose)| {
            run.truth.get(usize::try_from(tick).ok()?).map(|t| position_error_m(pose, *t))
        }));
        let lc = &run.stats.loop_closure;
        println!(
            "ring, loop closure {name}: {} ticks, final error {final_error_m:.3} m, odometry {odometry_error_m:.3} m, \
             online ATE {online_ate_m:.3} m, optimized ATE {optimized_ate_m:.3} m; closures proposed {}, accepted {}, \
             rejected low score {} ambiguous {} registration {} kernel {}; rebased {}",
            run.truth.len(),
            lc.proposed,
            lc.accepted,
            lc.rejected_low_score,
            lc.rejected_ambiguous,
            lc.rejected_registration,
            lc.rejected_by_kernel,
            run.rebased_insertions
        );
        (final_error_m, odometry_error_m, optimized_ate_m)
    };
    let (final_on_m, odometry_on_m, optimized_on_m) = report("on", &on);
    let (final_off_m, _, _) = report("off", &off);
    assert!(on.truth.len() > 1000, "the lap took only {} ticks", on.truth.len());
    assert!(odometry_on_m > 1.0, "odometry drifted only {odometry_on_m:.3} m over the lap");
    assert!(on.stats.loop_closure.accepted >= 1, "no loop closure accepted");
    assert!(final_on_m < 0.05, "final error {final_on_m:.3} m with loop closure");
    assert!(optimized_on_m < 0.05, "optimized ATE {optimized_on_m:.3} m");
    // The front end alone already holds this lap to centimetres, so the closures it finds agree
    // with the estimate (`consistent`) and need no optimisation: loop closure must then change
    // nothing for the worse.
    assert!(
        final_on_m <= final_off_m + 0.005,
        "with loop closure the final error {final_on_m:.3} m is worse than without ({final_off_m:.3} m)"
    );
    // Rebases, where closures disagree, are checked end to end in tests/zenoh_deploy.rs and
    // unit by unit in src/mapping/scan_insertion.rs.
    assert!(
        on.replica_grid.counts() == on.node_grid.counts(),
        "the map replica differs from the localization node's grid after the rebases"
    );
}

/// `gen:aliasing:1`: identical rooms off one corridor. A closest-rr SLAM trial covers it, its
/// trajectory error stays small, and either a candidate was rejected as ambiguous or by the
/// kernel, or the accepted closures were right (the optimised trajectory no worse than online).
#[test]
fn identical_rooms_do_not_bend_the_map() {
    let file = TrialFile::from_toml("[trial]\nworld = \"gen:aliasing:1\"\nstrategy = \"closest-rr\"\n")
        .expect("trial file");
    let config = TrialConfig::resolve(&file).expect("trial config");
    let (world, start) = generated("gen:aliasing:1");
    let setup = TrialSetup::new(world, start, &config).expect("setup");
    let s = run_trial(&config, &setup, |_| {}).summary;
    let lc = &s.loop_closure;
    println!(
        "aliasing: {:?} after {} ticks ({}), coverage {:.3}, ATE rmse {:.3} m max {:.3} m, optimized ATE {:?}; \
         closures proposed {}, accepted {}, rejected low score {} ambiguous {} registration {} kernel {}",
        s.termination,
        s.ticks,
        s.termination_detail,
        s.coverage,
        s.ate_rmse_m,
        s.ate_max_m,
        s.optimized_ate_rmse_m,
        lc.proposed,
        lc.accepted,
        lc.rejected_low_score,
        lc.rejected_ambiguous,
        lc.rejected_registration,
        lc.rejected_by_kernel
    );
    assert_eq!(s.localization, explore::nodes::LocalizationMode::Slam);
    assert_eq!(s.termination, Termination::NoFrontier, "{}", s.termination_detail);
    assert!(s.ate_max_m <= 0.15, "ATE max {:.3} m", s.ate_max_m);
    let optimized_m = s.optimized_ate_rmse_m.expect("an optimized trajectory");
    let some_rejected = lc.rejected_ambiguous + lc.rejected_by_kernel > 0;
    assert!(
        some_rejected || optimized_m <= s.ate_rmse_m + 0.02,
        "no candidate rejected as aliased, and the optimized ATE {optimized_m:.3} m exceeds the online {:.3} m",
        s.ate_rmse_m
    );
}

/// Down the corridor of `gen:aliasing:1` and back, heading bias 1.5 °/m: every return past a
/// door offers loop candidates among identical rooms. Either some were rejected as ambiguous or by
/// the kernel, or the accepted ones were right: the optimised trajectory is no worse than the
/// online one, and the final error stays small.
#[test]
fn identical_rooms_out_and_back_closes_no_wrong_loop() {
    let (world, _) = generated("gen:aliasing:1");
    let g = *world.geometry();
    let centre = WorldPoint::new(g.max_corner().x_m / 2.0, g.max_corner().y_m / 2.0);
    let centre_y_m = (0..40)
        .find_map(|k| {
            let probe = WorldPoint::new(centre.x_m + f64::from(k) * 0.25, centre.y_m);
            if !world.is_free_point(probe) {
                return None;
            }
            let (a, b) = free_run(&world, probe, (0, 1));
            (1.7..=2.3).contains(&(a.distance_m(b) + g.resolution_m)).then_some((a.y_m + b.y_m) / 2.0)
        })
        .expect("the corridor");
    let (west, east) = free_run(&world, WorldPoint::new(centre.x_m, centre_y_m), (1, 0));
    let out = vec![WorldPoint::new(west.x_m + 1.0, centre_y_m), WorldPoint::new(east.x_m - 1.0, centre_y_m)];
    let back = vec![out[1], WorldPoint::new(west.x_m + 1.5, centre_y_m)];
    let start = Pose2::new(out[0].x_m, out[0].y_m, 0.0);
    let noise = OdometryNoise { rotation_bias_rad_per_m: 1.5f64.to_radians(), ..OdometryNoise::default() };
    let drive_config = DriveConfig { odometry_noise: noise, ..DriveConfig::default() };
    let run = drive_path(&world, start, &[out, back], drive_config, &localization_config(&noise, true), 3000);
    let final_error_m =
        position_error_m(*run.estimate.last().expect("ticks"), *run.truth.last().expect("ticks"));
    let online_ate_m = rmse_m(run.estimate.iter().zip(&run.truth).map(|(e, t)| position_error_m(*e, *t)));
    let optimized_ate_m = rmse_m(run.stats.optimized_trajectory.iter().filter_map(|&(tick, pose)| {
        run.truth.get(usize::try_from(tick).ok()?).map(|t| position_error_m(pose, *t))
    }));
    let lc = &run.stats.loop_closure;
    println!(
        "aliasing out and back: {} ticks, corridor {:.2}..{:.2} m, final error {final_error_m:.3} m, online ATE \
         {online_ate_m:.3} m, optimized ATE {optimized_ate_m:.3} m; closures proposed {}, accepted {}, rejected low \
         score {} ambiguous {} registration {} kernel {}",
        run.truth.len(),
        west.x_m,
        east.x_m,
        lc.proposed,
        lc.accepted,
        lc.rejected_low_score,
        lc.rejected_ambiguous,
        lc.rejected_registration,
        lc.rejected_by_kernel
    );
    assert!(lc.proposed > 0, "the drive back offered no loop candidate");
    assert!(final_error_m <= 0.15, "final error {final_error_m:.3} m");
    assert!(
        lc.rejected_ambiguous + lc.rejected_by_kernel > 0 || optimized_ate_m <= online_ate_m + 0.02,
        "no candidate rejected as aliased and the optimized ATE {optimized_ate_m:.3} m exceeds the online {online_ate_m:.3} m"
    );
    assert!(
        optimized_ate_m <= online_ate_m + 0.02,
        "optimized ATE {optimized_ate_m:.3} m, online {online_ate_m:.3} m"
    );
}

/// An explorer whose robot never moves although its map says the way ahead is free: each
/// `STUCK_TIME_S` without progress is one stuck event and one replan around the marked spot;
/// after `max_stuck_attempts` of them it gives up with `ExplorerState::Stuck`.
#[test]
fn a_wedged_robot_makes_the_explorer_give_up() {
    const W: u32 = 80;
    const H: u32 = 41;
    const RES_M: f64 = 0.05;
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), RES_M, W, H);
    let config = ExplorerConfig::default();
    let max_attempts = config.max_stuck_attempts;
    let mut explorer = ExplorerNode::new(config, DT_S, geometry, 1);
    // Known free: columns 0..60 of a 2 m wide room, unknown beyond; the robot at cell (10, 20)
    // cannot move (a wall its map does not show).
    let known: Vec<CellUpdate> = (0..H)
        .flat_map(|y| {
            (0..60)
                .map(move |x| CellUpdate { flat_index: y * W + x, counts: CellCounts { hits: 0, misses: 4 } })
        })
        .collect();
    let pose = Pose2::new(10.5 * RES_M, 20.5 * RES_M, 0.0);
    let margin_ticks = 5;
    let bound_ticks = u64::from(max_attempts) * ((STUCK_TIME_S / DT_S).round() as u64 + margin_ticks);
    let mut stuck_at = None;
    for tick in 0..=bound_ticks {
        let cells = if tick == 0 { known.clone() } else { Vec::new() };
        let estimate = PoseEstimate { tick, pose_in_map: pose, registration_failures: 0 };
        let out =
            explorer.step(&estimate, &MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells });
        assert_ne!(out.status.state, ExplorerState::NoFrontier, "tick {tick}: gave up as no frontier");
        if out.status.state == ExplorerState::Stuck {
            stuck_at = Some(tick);
            break;
        }
    }
    let tick = stuck_at.unwrap_or_else(|| panic!("not stuck within {bound_ticks} ticks"));
    println!(
        "wedged explorer: stuck at tick {tick} (bound {bound_ticks}), {} stuck events",
        explorer.stuck_events()
    );
    assert_eq!(explorer.stuck_events(), u64::from(max_attempts));
}

/// A whole in-process trial whose drive collides with a wall that the laser does not see (a
/// glass door across the corridor): the map says free where the robot is blocked, and the trial
/// ends `stuck` with a detail that says so.
#[test]
fn a_trial_against_an_invisible_wall_ends_stuck() {
    // A 1.6 m × 20 m corridor; the drive's world has a 10 cm wall across it 3 m from the start.
    let res_m = 0.05;
    let (w, h) = (420u32, 52u32);
    let free_at = |x: u32, y: u32| (10..410).contains(&x) && (10..42).contains(&y);
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), res_m, w, h);
    let open: Vec<bool> = (0..w * h).map(|i| free_at(i % w, i / w)).collect();
    let walled: Vec<bool> =
        (0..w * h).map(|i| free_at(i % w, i / w) && !(100..102).contains(&(i % w))).collect();
    let seen = Arc::new(World::from_free_mask("glass-door", g, open).expect("world"));
    let felt = Arc::new(World::from_free_mask("glass-door", g, walled).expect("world"));
    let start = Pose2::new(2.0, 1.3, 0.0);
    let file = TrialFile::from_toml("").expect("trial file");
    let config = TrialConfig::resolve(&file).expect("trial config");
    let setup = TrialSetup::new(seen.clone(), start, &config).expect("setup");
    let map_geometry = config.map_geometry(&seen);
    let mut sensor = SensorNode::new(config.laser, seen.clone(), config.seed);
    let mut drive = DriveNode::new(config.drive, config.dt_s, &felt, start, config.seed);
    let mut localization = LocalizationNode::new(&config.localization, map_geometry);
    let mut explorer = ExplorerNode::new(config.explorer.clone(), config.dt_s, map_geometry, config.seed)
        .with_scan_history(config.localization.keeps_scan_history());
    let mut record = TrialRecord::new(&config, &setup);
    let (mut true_pose, mut odometry) = drive.initial_outputs();
    let max_ticks = 3000;
    let mut termination = None;
    for _ in 0..max_ticks {
        let scan = sensor.step(&true_pose);
        let loc = localization.step(&scan, &odometry, &true_pose);
        let out = explorer.step(&loc.estimate, &loc.map_update);
        let status = record.record_tick(
            &true_pose,
            &loc.estimate,
            out.goal.as_ref(),
            &out.status,
            localization.grid().expect("the node keeps its grid"),
        );
        if let TrialState::Finished(t) = status.state {
            termination = Some(t);
            break;
        }
        let moved = drive.step(&loc.estimate, &out.status, out.path.as_ref());
        true_pose = moved.true_pose;
        odometry = moved.odometry;
    }
    let termination = termination.unwrap_or_else(|| panic!("the trial ran {max_ticks} ticks without ending"));
    let counters = NodeCounters {
        plans: explorer.plans(),
        blocked_moves: drive.blocked_moves(),
        stuck_events: explorer.stuck_events(),
        localization: localization.stats(),
        timing_ms: Default::default(),
    };
    let s = record
        .finish(termination, localization.grid().expect("the node keeps its grid").clone(), counters, 0.0)
        .summary;
    println!(
        "invisible wall: {:?} at tick {} ({}), true x {:.2} m",
        s.termination, s.ticks, s.termination_detail, true_pose.true_pose_in_world.x_m
    );
    assert_eq!(s.termination, Termination::Stuck, "{}", s.termination_detail);
    assert!(s.termination_detail.contains("recovery attempts"), "{}", s.termination_detail);
    assert!(true_pose.true_pose_in_world.x_m < 5.0, "the robot passed the wall");
}

/// `gen:hall:1`: every beam at the start returns no echo (+inf). The SLAM trial must not end at
/// once: it explores, or ends with a termination whose detail says why.
#[test]
fn a_start_that_sees_nothing_does_not_end_the_trial() {
    let file =
        TrialFile::from_toml("[trial]\nworld = \"gen:hall:1\"\nsim_time_cap_s = 600.0\n").expect("file");
    let config = TrialConfig::resolve(&file).expect("trial config");
    let (world, start) = generated("gen:hall:1");
    let setup = TrialSetup::new(world, start, &config).expect("setup");
    let s = run_trial(&config, &setup, |_| {}).summary;
    println!(
        "hall: {:?} after {} ticks ({}), coverage {:.3}, ATE rmse {:.3} m, skipped scans {}, registration failures {}",
        s.termination,
        s.ticks,
        s.termination_detail,
        s.coverage,
        s.ate_rmse_m,
        s.skipped_scans,
        s.registration_failures
    );
    assert!(s.ticks > 10, "the trial ended after {} ticks: {}", s.ticks, s.termination_detail);
    assert!(
        s.coverage > 0.5 || (s.termination != Termination::NoFrontier && !s.termination_detail.is_empty()),
        "coverage {:.3} and termination {:?} ({})",
        s.coverage,
        s.termination,
        s.termination_detail
    );
}
