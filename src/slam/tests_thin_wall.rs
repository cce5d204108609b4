//! Tests of walls thinner than the normal radius, both of whose faces are mapped (a wall between
//! a corridor and a room the robot has been in): each face must be a line of its own, or every
//! point of the wall matches point to point and a scan driven along it is pulled back onto the
//! wall's discrete points (corridor shortening).

use super::*;
use crate::geometry::{Pose2, WorldPoint};

/// A map with the normal radius of the default configuration.
fn empty_map() -> PointMap {
    let config = SlamConfig::default();
    let geometry = GridGeometry::new(WorldPoint::new(-5.0, -5.0), 0.05, 400, 300);
    PointMap::new(geometry, config.min_point_distance_m, config.correspondence_start_m)
        .with_normal_radius(config.normal_radius_m)
}

/// A deterministic jitter of ±2 mm (a laser's noise without a random stream).
fn jitter(i: usize) -> f64 {
    [0.002, -0.001, -0.002, 0.0, 0.001][i % 5]
}

/// Inserts the face `y = y_m` for `x` in `[x0, x1]` every `step_m`, seen from `y = seen_from_y_m`.
fn insert_face(map: &mut PointMap, y_m: f64, (x0, x1): (f64, f64), step_m: f64, seen_from_y_m: f64) {
    let n = ((x1 - x0) / step_m).round() as usize;
    for i in 0..=n {
        let x = x0 + step_m * i as f64;
        map.insert_seen_from(WorldPoint::new(x, y_m + jitter(i)), WorldPoint::new(x, seen_from_y_m));
    }
}

/// The indices of the stored points within `tolerance_m` of the face `y = y_m`, away from its
/// ends.
fn face_points(map: &PointMap, y_m: f64, (x0, x1): (f64, f64)) -> Vec<u32> {
    (0..map.len() as u32)
        .filter(|&j| {
            let p = map.point(j);
            (p.y_m - y_m).abs() < 0.01 && p.x_m > x0 + 0.2 && p.x_m < x1 - 0.2
        })
        .collect()
}

/// A wall 10 cm thick (faces at y = 1.0 and 0.9, each seen from its own side, points 6 cm apart):
/// within the 15 cm normal radius a point's neighbours lie on both faces, which is not line-like.
/// Every point must still get its own face's line: the normal across the wall and an anchor on
/// its face. Before, all of them were corners, matched point to point.
#[test]
fn both_faces_of_a_thin_wall_are_lines() {
    let mut map = empty_map();
    let span = (0.0, 3.0);
    insert_face(&mut map, 1.0, span, 0.06, 3.0);
    insert_face(&mut map, 0.9, span, 0.06, -1.0);
    for face_y in [1.0, 0.9] {
        let points = face_points(&map, face_y, span);
        assert!(points.len() > 30, "{} points on the face y = {face_y}", points.len());
        for j in points {
            match map.surface(j) {
                Surface::Line([nx, ny], anchor) => {
                    assert!(ny.abs() > 0.999 && nx.abs() < 0.05, "point {j}: normal ({nx}, {ny})");
                    assert!(
                        (anchor.y_m - face_y).abs() < 0.005,
                        "point {j}: anchor {anchor:?} off its face y = {face_y}"
                    );
                }
                other => panic!("point {j} of the face y = {face_y}: {other:?}, not a line"),
            }
        }
    }
}

/// An inside corner (two walls meeting at (1, 1), seen from inside the room): every view lies on
/// one side, so the neighbourhood does not split into faces and the corner gets no line.
#[test]
fn an_inside_corner_stays_a_corner() {
    let mut map = empty_map();
    let eye = WorldPoint::new(0.3, 0.3);
    assert!(map.insert_seen_from(WorldPoint::new(1.0, 1.0), eye));
    for i in 0..20 {
        let t = 0.05 * i as f64;
        map.insert_seen_from(WorldPoint::new(t, 1.0), eye);
        map.insert_seen_from(WorldPoint::new(1.0, t), eye);
    }
    // Corner or Sparse (fewer than seven neighbours within the radius): matched point to point or
    // not at all, never along a line through it.
    let surface = map.surface(0);
    assert!(!matches!(surface, Surface::Line(..)), "the corner at (1, 1): {surface:?}");
}

/// A scan of a corridor between two thin walls (inner faces at y = ±1, outer faces at y = ±1.1,
/// mapped from the rooms beyond them), from the true pose: the corridor says nothing about the
/// position along it, so the registration must leave it where the prediction put it and call
/// the corridor degenerate. Matched point to point, the inner faces' points made the position
/// along the corridor look constrained and pulled it onto them.
#[test]
fn a_thin_walled_corridor_does_not_pull_the_scan_along() {
    let config = SlamConfig::default();
    let mut map = empty_map();
    let span = (-3.0, 9.0);
    insert_face(&mut map, 1.1, span, 0.06, 3.0);
    insert_face(&mut map, -1.1, span, 0.06, -3.0);
    // The inner faces as the laser sampled them from the corridor, 5.3 cm apart.
    insert_face(&mut map, 1.0, span, 0.053, 0.0);
    insert_face(&mut map, -1.0, span, 0.053, 0.0);
    for truth in [Pose2::new(0.37, 0.02, 0.0), Pose2::new(2.011, -0.1, 0.0), Pose2::new(4.5, 0.3, 0.0)] {
        // 181 beams over 180° onto the inner faces (|y| = 1), 1 cm of range jitter.
        let points: Vec<WorldPoint> = (0..181)
            .filter_map(|i| {
                let a = (i as f64 - 90.0).to_radians();
                let (s, c) = a.sin_cos();
                if s.abs() < 1e-6 {
                    return None;
                }
                let wall_y = if s > 0.0 { 1.0 } else { -1.0 };
                let t = (wall_y - truth.y_m) / s + 0.005 * jitter(i) / 0.002;
                (t > 0.0 && t <= 8.0).then(|| WorldPoint::new(t * c, t * s))
            })
            .collect();
        let scan = ScanPoints { points_in_robot: points, invalid_readings: 0 };
        let outcome = register(&scan, &map, truth, &config);
        assert!(outcome.converged && outcome.inliers > 100, "{truth:?}: {outcome:?}");
        let along_m = outcome.pose_in_map.x_m - truth.x_m;
        assert!(along_m.abs() < 0.002, "{truth:?}: pulled {along_m:+.4} m along the corridor");
        let information = information_per_inlier_min(&outcome).expect("inliers");
        assert!(
            information < config.degenerate_information,
            "{truth:?}: the corridor looks constrained along its length ({information:.3} per inlier)"
        );
    }
}
