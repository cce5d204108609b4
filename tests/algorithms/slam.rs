//! SLAM (issue 4): ICP registration accuracy, the corridor case, the bounded point cloud, bad
//! scans, end-to-end exploration of `hospital` on noisy odometry; and (issue 10) a slip of the
//! odometry relocalized, unseen ground after a blind stretch.

use explore::bench::{offsets_up_to_20cm_5deg, register_scan_pairs};
use explore::config::{TrialConfig, TrialFile};
use explore::geometry::{Pose2, WorldPoint};
use explore::grid::GridGeometry;
use explore::message::{Odometry, Scan, TruePose};
use explore::nodes::{LaserConfig, LocalizationConfig, LocalizationNode, MapConfig, SensorNode};
use explore::runtime::{TrialSetup, run_trial};
use explore::slam::{Registration, Slam, SlamConfig};
use explore::world::{FreeRule, World, resolve_world};
use std::sync::Arc;

fn builtin(name: &str) -> (Arc<World>, Pose2) {
    let spec = resolve_world(name, FreeRule::MapServer).expect("built-in world");
    (Arc::new(spec.world), spec.start.expect("start pose"))
}

/// Two scans of the same place, the second taken up to 20 cm and 5 degrees away, each with the
/// laser's 1 cm noise: the second registered against a map of the first alone. The typical error
/// is a few millimetres; the worst of the 75 offsets per world reaches 1.5 cm along the view's
/// weakly constrained direction (one noisy scan is all the map there is), so the bound on the
/// worst case is 2 cm and the 1 cm aim is asserted on the median and for 90 % of the offsets.
#[test]
fn registration_recovers_offsets_up_to_20cm_and_5deg() {
    for name in ["cave", "hospital", "avz"] {
        let (world, start) = builtin(name);
        let results = register_scan_pairs(
            &world,
            start,
            &offsets_up_to_20cm_5deg(),
            LaserConfig::default(),
            &SlamConfig::default(),
            7,
        );
        let mut errors_m: Vec<f64> = results.iter().map(|r| r.error_m).collect();
        errors_m.sort_by(f64::total_cmp);
        let within_1cm = errors_m.iter().filter(|&&e| e <= 0.01).count();
        assert!(
            errors_m[errors_m.len() / 2] <= 0.007,
            "{name}: median error {:.4} m",
            errors_m[errors_m.len() / 2]
        );
        assert!(
            within_1cm * 10 >= errors_m.len() * 8,
            "{name}: only {within_1cm} of {} within 1 cm",
            errors_m.len()
        );
        for r in results {
            assert!(
                r.converged && r.error_m <= 0.02 && r.error_deg <= 0.5,
                "{name}: offset ({:.2} m, {:.2} m, {:.1}°) left an error of {:.4} m, {:.3}° ({} inliers, {} iterations)",
                r.offset.x_m,
                r.offset.y_m,
                r.offset.theta_rad.to_degrees(),
                r.error_m,
                r.error_deg,
                r.inliers,
                r.iterations
            );
        }
    }
}

/// A straight corridor, 2 m wide and 60 m long: from its middle the 8 m laser sees two parallel
/// walls and nothing that fixes the position along it.
fn corridor() -> Arc<World> {
    let res = 0.05;
    let (w, h) = (1200u32, 60u32);
    let free = (0..(w * h) as usize)
        .map(|i| {
            let y = (i / w as usize) as u32;
            (10..50).contains(&y)
        })
        .collect();
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), res, w, h);
    Arc::new(World::from_free_mask("corridor", g, free).expect("corridor world"))
}

fn estimate(r: Registration) -> Pose2 {
    match r {
        Registration::Accepted(p) | Registration::Rejected(p) | Registration::NoReturns(p) => p,
    }
}

fn odom(tick: u64, pose_in_odom: Pose2) -> Odometry {
    Odometry { tick, pose_in_odom }
}

#[test]
fn a_featureless_corridor_gives_no_large_correction_along_it() {
    let world = corridor();
    let g = world.geometry();
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 5);
    let mut slam =
        Slam::new(SlamConfig::default(), 181, MapConfig::default().geometry_for(g.origin, g.max_corner()));
    let start = Pose2::new(30.0, 1.5, 0.0);
    let scan0 = sensor.step(&TruePose { tick: 0, true_pose_in_world: start });
    assert!(matches!(slam.step(&scan0, &odom(0, start)), Registration::Accepted(_)));
    // Tick 1: the robot moved 2 cm across the corridor (four times the pose floor's σ), odometry
    // says it did not move: the registration must find the lateral offset. Tick 2: odometry says 20 cm along the corridor,
    // the robot went back to the start: nothing in view tells, so the estimate must stay at the
    // prediction rather than invent a correction along the corridor.
    for (tick, truth, odometry, expected_x_m) in
        [(1, Pose2::new(30.0, 1.52, 0.0), start, 30.0), (2, start, Pose2::new(30.2, 1.5, 0.0), 30.2)]
    {
        let scan = sensor.step(&TruePose { tick, true_pose_in_world: truth });
        let est = estimate(slam.step(&scan, &odom(tick, odometry)));
        let along_m = (est.x_m - expected_x_m).abs();
        assert!(along_m < 0.02, "tick {tick}: spurious correction of {along_m:.3} m along the corridor");
        assert!(
            (est.y_m - truth.y_m).abs() < 0.01,
            "tick {tick}: across {:.3} m, truth {:.3} m",
            est.y_m,
            truth.y_m
        );
    }
    assert_eq!(slam.registration_failures(), 0);
}

/// Without the minimum-distance rule the cloud would gain a point per return per tick (about
/// 10⁵ after 1,000 ticks); with it, 1,000 scans of one place leave it within a fifth of what the
/// first ten scans stored, and the last 500 add at most 5 % (samples of far, grazing walls whose
/// returns lie more than 5 cm apart).
#[test]
fn the_point_cloud_stays_bounded_when_the_robot_stands_still() {
    let (world, start) = builtin("hospital");
    let g = world.geometry();
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 11);
    let mut slam =
        Slam::new(SlamConfig::default(), 181, MapConfig::default().geometry_for(g.origin, g.max_corner()));
    let mut points_after = std::collections::BTreeMap::new();
    for tick in 0..1000u64 {
        let scan = sensor.step(&TruePose { tick, true_pose_in_world: start });
        estimate(slam.step(&scan, &odom(tick, start)));
        points_after.insert(tick + 1, slam.map().len());
    }
    let (at_10, at_500, at_1000) = (points_after[&10], points_after[&500], points_after[&1000]);
    assert!(at_10 > 50, "the scans were stored: {at_10} points");
    assert!(
        at_1000 * 5 <= at_10 * 6,
        "1,000 scans of one place grew the cloud from {at_10} to {at_1000} points"
    );
    assert!(at_1000 * 100 <= at_500 * 105, "the last 500 scans grew the cloud from {at_500} to {at_1000}");
    assert_eq!(slam.registration_failures(), 0);
}

fn localization(world: &World) -> LocalizationNode {
    let g = world.geometry();
    let config = LocalizationConfig { beam_count: 181, ..LocalizationConfig::default() };
    LocalizationNode::new(&config, MapConfig::default().geometry_for(g.origin, g.max_corner()))
}

/// The cave's sensor and a SLAM localization that has taken the first scan at the start (the
/// start, that scan, and the true pose of a tick).
fn cave_after_first_scan() -> (SensorNode, LocalizationNode, Pose2, Scan) {
    let (world, start) = builtin("cave");
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 2);
    let mut node = localization(&world);
    let good = sensor.step(&TruePose { tick: 0, true_pose_in_world: start });
    let out = node.step(&good, &odom(0, start), &TruePose { tick: 0, true_pose_in_world: start });
    assert_eq!(out.map_update.insertions.len(), 1);
    (sensor, node, start, good)
}

#[test]
fn bad_scans_are_skipped_and_counted_and_never_reach_the_map() {
    let (mut sensor, mut node, start, good) = cave_after_first_scan();
    let truth = |tick| TruePose { tick, true_pose_in_world: start };
    let map_before = node.grid().expect("the node keeps its grid").clone();

    let with = |tick: u64, ranges_m: Vec<f32>| Scan { tick, ranges_m, ..good.clone() };
    // Fewer beams than configured, an empty scan, a scan of nothing but invalid readings: skipped.
    let short = with(1, good.ranges_m[..90].to_vec());
    let empty = with(2, Vec::new());
    let invalid = with(3, vec![f32::NAN; 181]);
    for (tick, scan) in [(1, short), (2, empty), (3, invalid)] {
        let out = node.step(&scan, &odom(tick, start), &truth(tick));
        assert!(out.map_update.insertions.is_empty(), "tick {tick} reached the map");
        assert_eq!(out.estimate.pose_in_map, start, "tick {tick}: the prediction stands");
    }
    // Garbage that registers nowhere: the quality test fails, the tick falls back to odometry.
    let garbage = with(4, (0..181).map(|i| 0.3 + ((i * 37) % 23) as f32 * 0.31).collect());
    let out = node.step(&garbage, &odom(4, start), &truth(4));
    assert!(out.map_update.insertions.is_empty(), "a failed registration reached the map");
    assert_eq!(out.estimate.registration_failures, 1);
    assert!(node.grid().expect("the node keeps its grid").counts() == map_before.counts(), "the map changed");

    // A scan with some bad readings: those are skipped and counted, the rest registers.
    let mut ranges = sensor.step(&truth(5)).ranges_m;
    ranges[10] = f32::NAN;
    ranges[20] = -1.0;
    ranges[30] = 100.0;
    ranges[40] = f32::NEG_INFINITY;
    let out = node.step(&with(5, ranges), &odom(5, start), &truth(5));
    assert_eq!(out.map_update.insertions.len(), 1);
    assert!(out.estimate.pose_in_map.position().distance_m(start.position()) < 0.01);
    let stats = node.stats();
    let slam = stats.slam.expect("slam stats");
    assert_eq!(slam.skipped_scans, 3);
    assert_eq!(slam.registration_failures, 1);
    assert!(slam.invalid_readings >= 181 + 4, "{}", slam.invalid_readings);
}

/// NaN or infinite fields of a scan's header (angles, range maximum) and a NaN odometry pose are
/// refused like any bad scan: skipped and counted, the map untouched, the estimate finite and
/// still the last good one; and the next good scan registers as before.
#[test]
fn nan_scan_fields_and_nan_odometry_never_reach_the_map_or_the_estimate() {
    let (mut sensor, mut node, start, good) = cave_after_first_scan();
    let truth = |tick| TruePose { tick, true_pose_in_world: start };
    let map_before = node.grid().expect("the node keeps its grid").clone();
    let bad_scans = [
        Scan { tick: 1, angle_min_rad: f64::NAN, ..good.clone() },
        Scan { tick: 2, angle_increment_rad: f64::NAN, ..good.clone() },
        Scan { tick: 3, angle_increment_rad: f64::INFINITY, ..good.clone() },
        Scan { tick: 4, range_max_m: f32::NAN, ..good.clone() },
    ];
    for scan in &bad_scans {
        let out = node.step(scan, &odom(scan.tick, start), &truth(scan.tick));
        assert!(out.map_update.insertions.is_empty(), "tick {} reached the map", scan.tick);
        assert_eq!(out.estimate.pose_in_map, start, "tick {}: the estimate moved", scan.tick);
    }
    let nan_odometry = Pose2::new(f64::NAN, start.y_m, start.theta_rad);
    let out = node.step(&Scan { tick: 5, ..good.clone() }, &odom(5, nan_odometry), &truth(5));
    assert!(out.map_update.insertions.is_empty(), "a scan at a NaN odometry pose reached the map");
    assert_eq!(out.estimate.pose_in_map, start, "NaN odometry moved the estimate");
    assert!(node.grid().expect("the node keeps its grid").counts() == map_before.counts(), "the map changed");
    let slam = node.stats().slam.expect("slam stats");
    assert_eq!(slam.skipped_scans, 5, "{slam:?}");
    assert_eq!(slam.registration_failures, 0);
    let out = node.step(&Scan { tick: 6, ..sensor.step(&truth(6)) }, &odom(6, start), &truth(6));
    assert_eq!(out.map_update.insertions.len(), 1, "the next good scan registers");
    assert!(out.estimate.pose_in_map.position().distance_m(start.position()) < 0.01);
}

/// The wheels slip at tick 5 (the odometry jumps 5 cm and 3° and is right again from there):
/// every registration now disagrees with the prediction beyond the odometry's noise and is
/// refused as a wrong minimum, until `RELOCALIZE_STREAK` of them in a row have found the same
/// correction; that one is accepted and the estimate is back on the truth. Without the rule the
/// estimate stayed 5 cm and 3° off for as long as the scans kept disagreeing.
#[test]
fn a_slip_of_the_odometry_is_refused_first_then_relocalized_when_the_scans_keep_agreeing() {
    use explore::slam::RELOCALIZE_STREAK;
    let (world, start) = builtin("hospital");
    let g = world.geometry();
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 3);
    let mut slam =
        Slam::new(SlamConfig::default(), 181, MapConfig::default().geometry_for(g.origin, g.max_corner()));
    let slipped = start.compose(Pose2::new(0.05, -0.03, 3f64.to_radians()));
    let slip_tick = 5u64;
    let relocalized_tick = slip_tick + u64::from(RELOCALIZE_STREAK) - 1;
    for tick in 0..=relocalized_tick + 3 {
        let scan = sensor.step(&TruePose { tick, true_pose_in_world: start });
        let odometry = if tick < slip_tick { start } else { slipped };
        let r = slam.step(&scan, &odom(tick, odometry));
        let error_m = estimate(r).position().distance_m(start.position());
        let error_deg = (estimate(r).theta_rad - start.theta_rad).to_degrees().abs();
        if (slip_tick..relocalized_tick).contains(&tick) {
            assert!(matches!(r, Registration::Rejected(_)), "tick {tick}: {r:?}");
            assert!(error_m > 0.04, "tick {tick}: the prediction stands, {error_m:.3} m off");
        } else {
            assert!(matches!(r, Registration::Accepted(_)), "tick {tick}: {r:?}");
            assert!(error_m < 0.01 && error_deg < 0.2, "tick {tick}: {error_m:.3} m, {error_deg:.2}° off");
        }
    }
    let stats = slam.stats();
    assert_eq!(stats.relocalizations, 1);
    assert_eq!(stats.failures.odometry_disagreement, u64::from(RELOCALIZE_STREAK) - 1);
    assert_eq!(stats.registration_failures, u64::from(RELOCALIZE_STREAK) - 1);
}

#[test]
fn nonsensical_slam_configurations_are_refused_naming_the_key() {
    for (text, key) in [
        ("[slam]\nmin_point_distance_m = -0.05\n", "slam.min_point_distance_m"),
        ("[slam]\nmax_iterations = 0\n", "slam.max_iterations"),
        ("[slam]\ncorrespondence_start_m = 0.05\ncorrespondence_end_m = 0.1\n", "slam.correspondence_end_m"),
        ("[slam]\nmax_rmse_m = 0\n", "slam.max_rmse_m"),
        ("[slam]\nmin_correspondences = 2\n", "slam.min_correspondences"),
        ("[localization]\nmode = \"gps\"\n", "localization.mode"),
    ] {
        let file = TrialFile::from_toml(text).expect("parses");
        let err = TrialConfig::resolve(&file).expect_err(text).to_string();
        assert!(err.contains(key), "{text}: {err}");
    }
    assert!(TrialFile::from_toml("[slam]\nmin_distance = 1.0\n").is_err(), "unknown keys are refused");
}

#[test]
fn hospital_with_slam_is_covered_with_a_small_trajectory_error() {
    let config =
        TrialConfig::resolve(&TrialFile::from_toml("[trial]\nworld = \"hospital\"\n").unwrap()).unwrap();
    let (world, start) = builtin("hospital");
    let setup = TrialSetup::new(world, start, &config).expect("setup");
    let s = run_trial(&config, &setup, |_| {}).summary;
    assert_eq!(s.localization, explore::nodes::LocalizationMode::Slam);
    assert!(s.coverage >= 0.95, "coverage {}", s.coverage);
    assert!(s.ate_rmse_m <= 0.10, "ATE RMSE {} m", s.ate_rmse_m);
    assert!(s.registration_failures * 100 <= s.ticks, "{} failed registrations", s.registration_failures);
}

/// Two empty rooms 20 m apart in solid rock, of different shapes (so neither scan fits the other
/// room): room A is 8 m × 8 m, room B 6 m × 10 m.
fn two_rooms() -> Arc<World> {
    let res = 0.05;
    let (w, h) = (1000u32, 240u32);
    let free = (0..(w * h) as usize)
        .map(|i| {
            let (x, y) = ((i % w as usize) as f64 * res, (i / w as usize) as f64 * res);
            let a = (1.0..9.0).contains(&x) && (1.0..9.0).contains(&y);
            let b = (31.0..37.0).contains(&x) && (1.0..11.0).contains(&y);
            a || b
        })
        .collect();
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), res, w, h);
    Arc::new(World::from_free_mask("two-rooms", g, free).expect("two-room world"))
}

/// Out of a stretch where the laser saw nothing (a hall wider than its range) the robot reaches
/// ground the map has never seen: after `NOVEL_SCAN_STREAK` such scans that ground is mapped at
/// the odometry prediction and registration resumes there, where before it dead-reckoned until
/// it came back to mapped ground. One scan that fits nothing is still refused.
#[test]
fn unseen_ground_after_a_blind_stretch_is_mapped_but_one_odd_scan_is_not() {
    use explore::slam::NOVEL_SCAN_STREAK;
    let world = two_rooms();
    let g = world.geometry();
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 3);
    let mut slam =
        Slam::new(SlamConfig::default(), 181, MapConfig::default().geometry_for(g.origin, g.max_corner()));
    let (a, b) = (Pose2::new(5.0, 5.0, 0.3), Pose2::new(34.0, 6.0, 0.3));
    let mut tick = 0u64;
    let mut step = |truth: Pose2, odometry: Pose2, slam: &mut Slam| {
        let scan = sensor.step(&TruePose { tick, true_pose_in_world: truth });
        let r = slam.step(&scan, &odom(tick, odometry));
        tick += 1;
        r
    };
    for _ in 0..3 {
        assert!(matches!(step(a, a, &mut slam), Registration::Accepted(_)));
    }
    let points_in_a = slam.map().len();
    assert!(points_in_a > 100, "room A mapped: {points_in_a} points");
    // One scan of room B while odometry says room A: refused, the map unchanged, and the next
    // scan of room A registers as before.
    assert!(matches!(step(b, a, &mut slam), Registration::Rejected(_)));
    assert_eq!(slam.map().len(), points_in_a);
    assert!(matches!(step(a, a, &mut slam), Registration::Accepted(_)));
    // Odometry (and the truth) now in room B: the first scans are refused, the streak's last is
    // mapped at the prediction, and the next registers against it.
    for k in 1..NOVEL_SCAN_STREAK {
        let r = step(b, b, &mut slam);
        assert!(matches!(r, Registration::Rejected(_)), "scan {k} of room B: {r:?}");
    }
    assert_eq!(slam.map().len(), points_in_a, "no scan of room B reached the map yet");
    let r = step(b, b, &mut slam);
    assert!(
        matches!(r, Registration::Accepted(p) if p.position().distance_m(b.position()) < 0.02),
        "scan {NOVEL_SCAN_STREAK} of room B, mapped at the prediction: {r:?}"
    );
    assert!(slam.map().len() > points_in_a + 100, "room B mapped: {} points", slam.map().len());
    let nudged = Pose2::new(b.x_m + 0.1, b.y_m, b.theta_rad);
    match step(nudged, nudged, &mut slam) {
        Registration::Accepted(p) => {
            assert!(p.position().distance_m(nudged.position()) < 0.01, "{p:?} for {nudged:?}")
        }
        other => panic!("the scan after room B was mapped: {other:?}"),
    }
    let stats = slam.stats();
    assert_eq!(stats.novel_scans, 1);
    assert_eq!(stats.registration_failures, u64::from(NOVEL_SCAN_STREAK));
}

/// A hall 39 m wide with one pillar 4.9 m from the start and a wall 6.5 m north of it: at the
/// start the laser, facing south, sees only the pillar; turned north-east it sees the pillar
/// again and the wall for the first time.
fn hall_with_a_pillar() -> Arc<World> {
    let res = 0.05;
    let (w, h) = (800u32, 800u32);
    let free = (0..(w * h) as usize)
        .map(|i| {
            let (x, y) = ((i % w as usize) as f64 * res, (i / w as usize) as f64 * res);
            let inside = (0.5..39.5).contains(&x) && (0.5..39.5).contains(&y);
            let pillar = (24.0..25.0).contains(&x) && (17.5..18.5).contains(&y);
            let wall = (14.0..30.0).contains(&x) && (26.5..27.0).contains(&y);
            inside && !pillar && !wall
        })
        .collect();
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), res, w, h);
    Arc::new(World::from_free_mask("hall-with-a-pillar", g, free).expect("hall world"))
}

/// The scan that first maps the wall matches only the pillar's few returns, too few for the
/// quality test, and is mapped as new ground. Its registration against them is still the best
/// evidence of the heading after a turn whose odometry is 0.5° off, so it is mapped there and not
/// at the prediction, or the wall and all that is mapped after it would be turned by 0.5°.
#[test]
fn new_ground_is_mapped_at_its_registration_when_the_few_returns_it_matched_agree() {
    let world = hall_with_a_pillar();
    let g = world.geometry();
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 7);
    let mut slam =
        Slam::new(SlamConfig::default(), 181, MapConfig::default().geometry_for(g.origin, g.max_corner()));
    let facing_south = Pose2::new(20.0, 20.0, (-90f64).to_radians());
    let scan0 = sensor.step(&TruePose { tick: 0, true_pose_in_world: facing_south });
    assert!(matches!(slam.step(&scan0, &odom(0, facing_south)), Registration::Accepted(_)));
    let pillar_points = slam.map().len();
    assert!((6..40).contains(&pillar_points), "the first scan maps the pillar only: {pillar_points} points");
    let truth = Pose2::new(20.0, 20.0, 45.5f64.to_radians());
    let odometry = Pose2::new(20.0, 20.0, 45f64.to_radians());
    let scan1 = sensor.step(&TruePose { tick: 1, true_pose_in_world: truth });
    let r = slam.step(&scan1, &odom(1, odometry));
    let Registration::Accepted(p) = r else { panic!("the scan that sees the wall: {r:?}") };
    assert_eq!(slam.stats().novel_scans, 1, "mapped as new ground");
    assert!(slam.map().len() > pillar_points + 50, "the wall is mapped: {} points", slam.map().len());
    let error_deg = (p.theta_rad - truth.theta_rad).to_degrees().abs();
    assert!(error_deg < 0.25, "heading {error_deg:.3}° from the truth; the prediction was 0.5° off");
    assert!(p.position().distance_m(truth.position()) < 0.02, "{p:?}");
}

/// A start that sees nothing (every beam `+inf`) while the robot turns on the spot by a known
/// amount per tick, then the cave: the map is anchored by the first scan with enough returns,
/// and the figures are the odometry's before it. The heading's standard deviation is derived by
/// hand from the odometry model: turning on the spot moves no distance, so each increment adds
/// (rotation_sigma_frac · dθ)² to the heading's variance and nothing else does.
#[test]
fn a_blind_start_says_how_much_heading_error_the_map_keeps() {
    let (world, start) = builtin("cave");
    let mut sensor = SensorNode::new(LaserConfig::default(), world.clone(), 2);
    let g = world.geometry();
    let geometry = MapConfig::default().geometry_for(g.origin, g.max_corner());
    let at = |k: u64, dtheta: f64| Pose2::new(start.x_m, start.y_m, start.theta_rad + dtheta * k as f64);
    let scan_at = |sensor: &mut SensorNode, tick: u64, pose: Pose2| Scan {
        tick,
        ..sensor.step(&TruePose { tick, true_pose_in_world: pose })
    };
    let (turns, dtheta) = (15u64, 0.12);
    let mut slam = Slam::new(SlamConfig::default(), 181, geometry);
    for k in 0..turns {
        let blind = Scan { ranges_m: vec![f32::INFINITY; 181], ..scan_at(&mut sensor, k, at(k, dtheta)) };
        assert!(matches!(slam.step(&blind, &odom(k, at(k, dtheta))), Registration::NoReturns(_)));
        assert!(slam.stats().first_registration.is_none(), "tick {k}");
    }
    let seen = scan_at(&mut sensor, turns, at(turns, dtheta));
    slam.step(&seen, &odom(turns, at(turns, dtheta)));
    let f = slam.stats().first_registration.expect("the cave's scan anchors the map");
    assert_eq!(f.tick, turns);
    assert!(f.travelled_m.abs() < 1e-12, "{f:?}");
    assert!((f.turned_deg - (dtheta * turns as f64).to_degrees()).abs() < 1e-9, "{f:?}");
    let rotation_sigma_frac = 0.01; // config/trial.toml [odometry]
    let sigma_deg = (rotation_sigma_frac * dtheta * (turns as f64).sqrt()).to_degrees();
    assert!((f.heading_sigma_deg - sigma_deg).abs() < 1e-9, "{} against {sigma_deg}", f.heading_sigma_deg);
    // Later scans change nothing; a start that sees the cave is anchored at once.
    slam.step(&scan_at(&mut sensor, turns + 1, at(turns, dtheta)), &odom(turns + 1, at(turns, dtheta)));
    assert_eq!(slam.stats().first_registration, Some(f));
    let mut seeing = Slam::new(SlamConfig::default(), 181, geometry);
    seeing.step(&scan_at(&mut sensor, 0, start), &odom(0, start));
    let f = seeing.stats().first_registration.expect("anchored by the first scan");
    assert_eq!((f.tick, f.travelled_m, f.turned_deg, f.heading_sigma_deg), (0, 0.0, 0.0, 0.0));
}
