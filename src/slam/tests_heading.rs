//! Tests of the heading reference inside the registration: a map that drifted in heading is
//! pulled back onto the building's direction, by as much as the prior's weight says.

use super::*;
use crate::bench::synthetic::{L_ROOM, polygon, ray_cast};
use crate::geometry::{Pose2, WorldPoint};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The heading error (degrees) of a scan at `truth` in the L-shaped room, registered with the
/// prediction at the truth against a map of the room that is turned by `drift_deg` about the
/// robot (as a heading error the map inherited from earlier scans leaves it), with the heading
/// reference from scans at the true poses and `weight` (0: none).
fn heading_error_deg(drift_deg: f64, weight: f64) -> f64 {
    let walls = polygon(&L_ROOM, 0.0);
    let config = SlamConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth = Pose2::new(1.5, 1.5, 0.3);
    let geometry = GridGeometry::new(WorldPoint::new(-2.0, -2.0), 0.05, 280, 280);
    let mut map = PointMap::new(geometry, config.min_point_distance_m, config.correspondence_start_m)
        .with_normal_radius(config.normal_radius_m);
    let turn = Pose2::new(0.0, 0.0, drift_deg.to_radians());
    let mut reference = HeadingReference::new();
    for k in 0..12 {
        let at = Pose2::new(1.2 + 0.1 * f64::from(k), 1.4, 0.1 + 0.08 * f64::from(k));
        let scan = ray_cast(&walls, at, &mut rng);
        reference.observe(&scan_segments(&scan, 0.01), at.theta_rad);
        for p in &scan {
            // Turned about the truth's position.
            let q = at.transform_point(*p);
            let r = turn.transform_point(WorldPoint::new(q.x_m - truth.x_m, q.y_m - truth.y_m));
            let seen_from = turn.transform_point(WorldPoint::new(at.x_m - truth.x_m, at.y_m - truth.y_m));
            map.insert_seen_from(
                WorldPoint::new(r.x_m + truth.x_m, r.y_m + truth.y_m),
                WorldPoint::new(seen_from.x_m + truth.x_m, seen_from.y_m + truth.y_m),
            );
        }
    }
    let established = reference.reference_rad().expect("the room's walls establish a reference");
    assert!(established.abs().to_degrees() < 0.1, "{}", established.to_degrees());
    let points = ray_cast(&walls, truth, &mut rng);
    let heading = reference
        .prior(&scan_segments(&points, 0.01), truth.theta_rad)
        .map(|h| HeadingPrior { information: h.information * weight, ..h });
    assert!(heading.is_some());
    let floor = Vector3::new(
        config.pose_sigma_floor_m.powi(-2),
        config.pose_sigma_floor_m.powi(-2),
        config.pose_sigma_floor_rad.powi(-2),
    );
    let prior = PosePrior {
        pose_in_map: truth,
        information: Matrix3::from_diagonal(&floor),
        scan_weight: config.scan_sigma_m.powi(-2),
        heading,
    };
    let scan = ScanPoints { points_in_robot: points, invalid_readings: 0 };
    let out = register_with_prior(&scan, &map, truth, Some(&prior), &config);
    assert!(out.converged, "{out:?}");
    normalize_angle_rad(out.pose_in_map.theta_rad - truth.theta_rad).to_degrees()
}

#[test]
fn a_map_turned_in_heading_is_pulled_back_onto_the_reference() {
    // Without the reference the scan follows the turned map (the odometry prior at the truth
    // holds it back only a little) ...
    let without = heading_error_deg(0.6, 0.0);
    assert!(without > 0.4, "{without}");
    // ... with it, the walls' directions pull it towards the truth, the more the heavier.
    let default = heading_error_deg(0.6, HEADING_REFERENCE_WEIGHT_DEFAULT);
    let heavy = heading_error_deg(0.6, 4.0);
    assert!(default < without - 0.02, "{default} against {without}");
    assert!(heavy < default - 0.1, "{heavy} against {default}");
}

#[test]
fn a_map_turned_beyond_the_tolerance_is_left_to_the_scan() {
    // Walls 2° off the reference are not the building's direction: no prior at all.
    let walls = polygon(&L_ROOM, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut reference = HeadingReference::new();
    for k in 0..12 {
        let at = Pose2::new(1.5, 1.5, 0.05 * f64::from(k));
        reference.observe(&scan_segments(&ray_cast(&walls, at, &mut rng), 0.01), at.theta_rad);
    }
    let at = Pose2::new(1.5, 1.5, 0.2);
    let segments = scan_segments(&ray_cast(&walls, at, &mut rng), 0.01);
    assert!(reference.prior(&segments, at.theta_rad).is_some());
    assert!(reference.prior(&segments, at.theta_rad + 2f64.to_radians()).is_none());
}
