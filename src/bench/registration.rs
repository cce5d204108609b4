//! [`register_scan_pairs`]: ICP registration of scans taken at known offsets from a reference pose against
//! the map of the reference's scan, each a [`PairRegistration`] with its error and time; the offsets of the
//! accuracy test are [`offsets_up_to_20cm_5deg`].

use crate::geometry::{LaserConfig, Pose2, normalize_angle_rad};
use crate::message::TruePose;
use crate::nodes::SensorNode;
use crate::slam::{PointMap, ScanPoints, SlamConfig, register};
use crate::world::World;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// One registration of a scan pair: the second scan, taken `offset` away from the first, is
/// registered against the first from the first's pose (the prediction misses by `offset`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairRegistration {
    pub offset: Pose2,
    pub error_m: f64,
    pub error_deg: f64,
    /// The registered pose minus the truth, in the reference's frame.
    pub error_in_reference: Pose2,
    pub inliers: u32,
    pub iterations: u32,
    pub converged: bool,
    pub time_ms: f64,
}

/// Registers scans of `world` taken at `reference ⊕ offset` against the map of one scan taken at
/// `reference`, for each offset; laser noise as in `laser`, seeded.
pub fn register_scan_pairs(
    world: &Arc<World>,
    reference: Pose2,
    offsets: &[Pose2],
    laser: LaserConfig,
    config: &SlamConfig,
    seed: u64,
) -> Vec<PairRegistration> {
    let mut sensor = SensorNode::new(laser, world.clone(), seed);
    let map_geometry = crate::nodes::MapConfig::default()
        .geometry_for(world.geometry().origin, world.geometry().max_corner());
    let mut map = PointMap::new(map_geometry, config.min_point_distance_m, config.correspondence_start_m)
        .with_normal_radius(config.normal_radius_m);
    let first = ScanPoints::from_scan(&sensor.step(&TruePose { tick: 0, true_pose_in_world: reference }));
    for p in &first.points_in_robot {
        map.insert(reference.transform_point(*p));
    }
    offsets
        .iter()
        .map(|&offset| {
            let truth = reference.compose(offset);
            let scan = sensor.step(&TruePose { tick: 1, true_pose_in_world: truth });
            let points = ScanPoints::from_scan(&scan);
            let t0 = Instant::now();
            let out = register(&points, &map, reference, config);
            let time_ms = t0.elapsed().as_secs_f64() * 1e3;
            let e = out.pose_in_map;
            PairRegistration {
                offset,
                error_m: e.position().distance_m(truth.position()),
                error_in_reference: {
                    let d = reference.between(e);
                    let t = reference.between(truth);
                    Pose2::new(d.x_m - t.x_m, d.y_m - t.y_m, normalize_angle_rad(d.theta_rad - t.theta_rad))
                },
                error_deg: normalize_angle_rad(e.theta_rad - truth.theta_rad).abs().to_degrees(),
                inliers: out.inliers,
                iterations: out.iterations,
                converged: out.converged,
                time_ms,
            }
        })
        .collect()
}

/// Offsets on a grid up to 20 cm and 5 degrees (the accuracy test's range): every combination of
/// x, y in {-0.2, -0.1, 0, 0.1, 0.2} m and theta in {-5, 0, 5} degrees.
pub fn offsets_up_to_20cm_5deg() -> Vec<Pose2> {
    let mut out = Vec::new();
    for x in [-0.2, -0.1, 0.0, 0.1, 0.2] {
        for y in [-0.2, -0.1, 0.0, 0.1, 0.2] {
            for th in [-5.0f64, 0.0, 5.0] {
                out.push(Pose2::new(x, y, th.to_radians()));
            }
        }
    }
    out
}
