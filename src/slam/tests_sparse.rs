//! Tests of registrations with few returns (a place wider than the laser's range, a start in a
//! big room): they may not leave the heading to the odometry's error.

use super::*;
use crate::geometry::{Pose2, WorldPoint};
use crate::message::{Odometry, Scan};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two short walls: ahead (x = 3 m, |y| ≤ 0.3 m) and ahead-left (y = 2.6 m, 1.2 ≤ x ≤ 1.8 m).
const WALLS: [((f64, f64), (f64, f64)); 2] = [((3.0, -0.3), (3.0, 0.3)), ((1.2, 2.6), (1.8, 2.6))];

/// A scan of [`WALLS`] from `pose`, 181 beams over 180°, 1 cm of uniform noise: about 22
/// returns, fewer than the quality test's 30.
fn sparse_scan(tick: u64, pose: Pose2, rng: &mut ChaCha8Rng) -> Scan {
    let increment = 1f64.to_radians();
    let ranges_m = (0..181)
        .map(|i| {
            let (s, c) = (pose.theta_rad - std::f64::consts::FRAC_PI_2 + f64::from(i) * increment).sin_cos();
            let hit = WALLS.iter().filter_map(|&((ax, ay), (bx, by))| {
                // pose + t (c, s) = a + u (b − a)
                let (ex, ey) = (bx - ax, by - ay);
                let det = -c * ey + s * ex;
                let (wx, wy) = (ax - pose.x_m, ay - pose.y_m);
                let (t, u) = ((-wx * ey + wy * ex) / det, (c * wy - s * wx) / det);
                (det.abs() > 1e-12 && t > 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
            });
            match hit.reduce(f64::min) {
                Some(t) => (t + rng.random_range(-0.01..0.01)) as f32,
                None => f32::INFINITY,
            }
        })
        .collect();
    Scan {
        tick,
        angle_min_rad: -std::f64::consts::FRAC_PI_2,
        angle_increment_rad: increment,
        range_max_m: 8.0,
        ranges_m,
    }
}

/// Turning in place before two short walls, with odometry that turns 1 % too far (its noise model's
/// rotation sigma): each registration has fewer inliers than the quality test asks for, yet
/// agrees with the odometry and passes every other test, so it is accepted and corrects the
/// heading. Before, each was refused (the scan is not new ground: it sees what is mapped) and the
/// heading took the odometry's whole error (0.2° here), which the bound below tells apart.
#[test]
fn a_few_sound_returns_keep_the_heading() {
    let config = SlamConfig::default();
    let geometry = GridGeometry::new(WorldPoint::new(-10.0, -10.0), 0.05, 400, 400);
    let mut slam = Slam::new(config, 181, geometry);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let step_rad = 2f64.to_radians();
    let mut estimate = Pose2::new(0.0, 0.0, 0.0);
    for k in 0..=10u64 {
        let truth = Pose2::new(0.0, 0.0, step_rad * k as f64);
        let odometry = Odometry { tick: k, pose_in_odom: Pose2::new(0.0, 0.0, 1.01 * step_rad * k as f64) };
        estimate = match slam.step(&sparse_scan(k, truth, &mut rng), &odometry) {
            Registration::Accepted(p) => p,
            other => panic!("tick {k}: {other:?}"),
        };
    }
    let error_deg = (estimate.theta_rad - 20f64.to_radians()).to_degrees();
    // Two short walls hold the heading only loosely (the prior's floor is 0.3°), but they pull it
    // towards the truth rather than letting it take the odometry's error.
    // ICP's robust kernel weighs down the returns that fit the two short walls worst, and with so
    // few returns those carry much of the heading: 0.176° is left with it, 0.153° without it. A
    // refused registration keeps the whole 0.2°.
    assert!(error_deg.abs() < 0.95 * 0.2, "heading error {error_deg:.3}° (the odometry's is 0.2°)");
    assert_eq!(slam.stats().registration_failures, 0);
}
