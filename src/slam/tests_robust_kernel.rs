//! Tests of ICP's robust kernel (see [`super::robust_kernel`]): returns within the correspondence
//! gate that fit the stored surface badly must not pull the pose with full weight; a rigid offset
//! of every return is no outlier; and a corridor's few returns along it keep their weight.

use super::*;
use crate::geometry::{Pose2, WorldPoint};
use nalgebra::{Matrix3, Vector3};

/// The front end's prior at `pose`: the pose floor's information (the tightest it gets).
fn floor_prior(pose: Pose2, config: &SlamConfig) -> PosePrior {
    let (t, r) = (config.pose_sigma_floor_m.powi(-2), config.pose_sigma_floor_rad.powi(-2));
    PosePrior {
        pose_in_map: pose,
        information: Matrix3::from_diagonal(&Vector3::new(t, t, r)),
        scan_weight: config.scan_sigma_m.powi(-2),
        heading: None,
    }
}

/// A 4 × 3 m room (walls at x = ±2 m, y = ±1.5 m) sampled every `step_m` from `offset_m` on,
/// the points seen from the origin.
fn room_points(step_m: f64, offset_m: f64) -> Vec<WorldPoint> {
    let mut points = Vec::new();
    let along = |from: f64, to: f64| {
        let n = ((to - from - offset_m) / step_m).floor() as usize;
        (0..=n).map(move |i| from + offset_m + step_m * i as f64)
    };
    for x in along(-1.9, 1.9) {
        points.push(WorldPoint::new(x, -1.5));
        points.push(WorldPoint::new(x, 1.5));
    }
    for y in along(-1.4, 1.4) {
        points.push(WorldPoint::new(-2.0, y));
        points.push(WorldPoint::new(2.0, y));
    }
    points
}

/// `points` mapped from the origin.
fn map_of(points: Vec<WorldPoint>) -> PointMap {
    let config = SlamConfig::default();
    let geometry = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 200, 200);
    let mut map = PointMap::new(geometry, 0.03, config.correspondence_start_m)
        .with_normal_radius(config.normal_radius_m);
    for p in points {
        map.insert_seen_from(p, WorldPoint::new(0.0, 0.0));
    }
    map
}

/// The room mapped from the origin, points 3 cm apart.
fn room_map() -> PointMap {
    map_of(room_points(0.03, 0.0))
}

/// A scan from the true pose (the origin) of the room's walls, sampled between the stored points,
/// plus 40 returns of a low obstacle 4 cm in front of the lower wall (x in [−1, 1) m): within the
/// final 10 cm gate, so they are matched to that wall with a 4 cm residual each.
///
/// Least squares with equal weights settles the lateral offset where the residuals along y sum to
/// zero: about 125 returns on each long wall, so the 40 pull the pose by 40 · 4 cm / (250 + 40) ≈
/// 5.5 mm towards the lower wall (the plain registration, which has no kernel, shows it). With the
/// Cauchy kernel at the final gate's scale (c = 1 cm), each of them weighs about 1 / (1 + 3.5²)
/// of a return on the wall (3.5 cm: their residual at the plain rows' consensus): a pull of well
/// under a millimetre.
#[test]
fn returns_off_the_stored_wall_pull_the_pose_only_a_little() {
    let map = room_map();
    let mut points = room_points(0.03, 0.015);
    let wall_returns = points.iter().filter(|p| p.y_m.abs() == 1.5).count();
    assert!((240..=260).contains(&wall_returns), "{wall_returns} returns on the long walls");
    points.extend((0..40).map(|i| WorldPoint::new(-1.0 + 0.05 * f64::from(i), -1.46)));
    let scan = ScanPoints { points_in_robot: points, invalid_readings: 0 };
    let config = SlamConfig::default();
    let origin = Pose2::new(0.0, 0.0, 0.0);
    let plain = register(&scan, &map, origin, &config);
    assert!(plain.pose_in_map.y_m < -4e-3, "without the kernel: {plain:?}");
    let out = register_with_prior(&scan, &map, origin, Some(&floor_prior(origin, &config)), &config);
    assert!(out.converged, "{out:?}");
    let p = out.pose_in_map;
    assert!(p.y_m.abs() < 1e-3, "pulled {:.2} mm across the room: {out:?}", p.y_m * 1e3);
    assert!(p.x_m.abs() < 1e-3 && p.theta_rad.abs() < 0.02f64.to_radians(), "{out:?}");
}

/// Without returns off the walls the kernel changes nothing of the answer: the same scan without
/// the obstacle registers to the true pose, from a prediction 5 cm and 2° off, with a prior there
/// as loose as the scan (the kernel weighs each residual at the rows' own consensus, so an offset
/// shared by every return is not weighed down).
#[test]
fn a_clean_scan_still_converges_from_a_few_centimetres_off() {
    let map = room_map();
    let scan = ScanPoints { points_in_robot: room_points(0.03, 0.015), invalid_readings: 0 };
    let config = SlamConfig::default();
    let prediction = Pose2::new(0.05, -0.04, 2f64.to_radians());
    let loose = PosePrior { information: Matrix3::identity() * 100.0, ..floor_prior(prediction, &config) };
    let out = register_with_prior(&scan, &map, prediction, Some(&loose), &config);
    assert!(out.converged, "{out:?}");
    let p = out.pose_in_map;
    assert!(p.position().distance_m(WorldPoint::new(0.0, 0.0)) < 1e-3, "{out:?}");
    assert!(p.theta_rad.abs() < 0.02f64.to_radians(), "{out:?}");
}

/// A rigid offset is no outlier: the robot moved 2 cm across the room (four floor sigmas) while
/// the prior says it stayed. Every return is 2 cm off its wall at the prior, where the kernel
/// would weigh them at a fifth and hand the pose to the prior (about 11 mm found); weighed at
/// their own consensus, they keep full weight and the registration finds what plain least
/// squares with the same prior finds (17.4 mm: the prior's floor holds back the rest).
#[test]
fn an_offset_of_every_return_is_found_as_without_the_kernel() {
    let map = room_map();
    let points = room_points(0.03, 0.015).into_iter().map(|p| WorldPoint::new(p.x_m, p.y_m - 0.02)).collect();
    let scan = ScanPoints { points_in_robot: points, invalid_readings: 0 };
    let config = SlamConfig::default();
    let origin = Pose2::new(0.0, 0.0, 0.0);
    let out = register_with_prior(&scan, &map, origin, Some(&floor_prior(origin, &config)), &config);
    assert!(out.converged, "{out:?}");
    assert!(out.pose_in_map.y_m > 0.016, "found {:.2} mm of 20: {out:?}", out.pose_in_map.y_m * 1e3);
}

/// A corridor's position along it rests on the few returns of a niche's end faces: a 2 m wide
/// corridor, walls along y = ±1 m over x in [−4, 4] m, and a niche 0.15 m deep in the upper wall
/// whose two end faces (x = 1 and 1.5 m, 6 returns each) are all that constrains x. The robot
/// moved 3 cm further along than the prior (σ = 1 cm) says. The end faces' returns are 3 cm off
/// at the prior, and at the plain rows' consensus too, which leaves x at the prior (12 rows of
/// about 550 are below `slam.degenerate_information`): weighed by the kernel they would count a
/// tenth, and the prior would keep the pose within a few millimetres of itself. As the rows of
/// the scan's weak direction they keep their weight, and the pose goes as far as plain least
/// squares with the same prior takes it (about 1.7 cm: 12 rows at σ = 3 cm against the prior).
#[test]
fn the_few_returns_along_a_corridor_keep_their_weight() {
    let mut walls = Vec::new();
    for i in 0..=266 {
        let x = -4.0 + 0.03 * f64::from(i);
        walls.push(WorldPoint::new(x, -1.0));
        if !(1.0..=1.5).contains(&x) {
            walls.push(WorldPoint::new(x, 1.0));
        }
    }
    for i in 0..=5 {
        let y = 1.0 + 0.03 * f64::from(i);
        walls.push(WorldPoint::new(1.0, y));
        walls.push(WorldPoint::new(1.5, y));
    }
    let map = map_of(walls.clone());
    let points = walls.iter().map(|p| WorldPoint::new(p.x_m - 0.03, p.y_m)).collect();
    let scan = ScanPoints { points_in_robot: points, invalid_readings: 0 };
    let config = SlamConfig::default();
    let origin = Pose2::new(0.0, 0.0, 0.0);
    let prior = PosePrior { information: Matrix3::identity() * 1e4, ..floor_prior(origin, &config) };
    let out = register_with_prior(&scan, &map, origin, Some(&prior), &config);
    assert!(
        out.pose_in_map.x_m > 0.012,
        "moved {:.1} mm of 30 along the corridor: {out:?}",
        out.pose_in_map.x_m * 1e3
    );
}
