//! SLAM along a long corridor (door frames and niches its only features along it): the distance
//! along it against the true one and odometry's, with the default laser and a noisier one.

use super::slam_robustness::{drive_path, drive_path_with_laser, free_run, generated, localization_config};
use explore::config::{TrialConfig, TrialFile};
use explore::geometry::{Pose2, WorldPoint};
use explore::nodes::{DriveConfig, LocalizationConfig, OdometryNoise};
use explore::slam::SlamConfig;
use explore::world::World;
use std::sync::Arc;

/// `gen:corridor:1` and a start 1.5 m into its corridor, on its centre line, facing along it.
fn corridor_start() -> (Arc<World>, Pose2) {
    let (world, _) = generated("gen:corridor:1");
    let g = *world.geometry();
    let probe = WorldPoint::new(g.max_corner().x_m / 2.0, g.max_corner().y_m / 2.0);
    let (low, high) = free_run(&world, probe, (0, 1));
    let centre_y_m = (low.y_m + high.y_m) / 2.0;
    let (west, _) = free_run(&world, WorldPoint::new(probe.x_m, centre_y_m), (1, 0));
    (world, Pose2::new(west.x_m + 1.5, centre_y_m, 0.0))
}

/// 35 m down the 2 m corridor of `gen:corridor:1` (door frames and niches the only features along
/// it): the SLAM's distance along the corridor is within 0.2 m of the true one and closer than
/// odometry's (1 % scale bias and 2 % noise by default). With the odometry calibration on (the
/// default, see README "SLAM"; set here so that the test keeps testing it): without it the SLAM
/// ends 0.203 m off (true 34.748 m, slam 34.951 m, odometry 35.014 m), with it 0.08 m; with the
/// pose floor of 0.5 cm / 0.3°, 0.10 m (true 34.848 m, slam 34.951 m, odometry 35.116 m).
#[test]
fn long_corridor_distance_is_better_than_odometry() {
    let (world, start) = corridor_start();
    let centre_y_m = start.y_m;
    let length_m = 35.0;
    let end = WorldPoint::new(start.x_m + length_m, centre_y_m);
    let noise = OdometryNoise::default();
    let run = drive_path(
        &world,
        start,
        &[vec![start.position(), end]],
        DriveConfig::default(),
        &LocalizationConfig {
            slam: SlamConfig { odometry_calibration: true, ..localization_config(&noise, true).slam },
            ..localization_config(&noise, true)
        },
        1500,
    );
    let (truth, estimate, odometry) = (
        run.truth.last().expect("ticks"),
        run.estimate.last().expect("ticks"),
        run.odometry.last().expect("ticks"),
    );
    let true_distance_m = truth.x_m - start.x_m;
    let slam_distance_m = estimate.x_m - start.x_m;
    let odometry_distance_m = odometry.x_m - start.x_m;
    println!(
        "corridor: true {true_distance_m:.3} m, slam {slam_distance_m:.3} m, odometry {odometry_distance_m:.3} m \
         ({} ticks, {} degenerate registrations)",
        run.truth.len(),
        run.stats.degenerate_registrations
    );
    assert!(true_distance_m > length_m - 1.0, "the robot drove only {true_distance_m:.2} m");
    let slam_error_m = (slam_distance_m - true_distance_m).abs();
    let odometry_error_m = (odometry_distance_m - true_distance_m).abs();
    assert!(slam_error_m <= 0.2, "slam is {slam_error_m:.3} m off along the corridor");
    assert!(
        slam_error_m < odometry_error_m,
        "slam ({slam_error_m:.3} m off) is no better than odometry ({odometry_error_m:.3} m off)"
    );
}

/// The same 35 m of `gen:corridor:1` with a laser twice as noisy (2 cm), configured as a user
/// would (`[laser] range_noise_sigma_m = 0.02`, the back end off, everything else the defaults):
/// the SLAM does not shorten the corridor (its distance along it at most 0.3 m short of the true
/// one) and stays within 0.1 m across it. The normal radius the configuration derives for that
/// laser (30 cm) is what holds it: with the 15 cm radius of the 1 cm laser
/// (`slam.normal_radius_m = 0.15`) the SLAM ended 1.07 m short (true 36.042 m, slam 34.970 m;
/// `slam::NORMAL_RADIUS_NOISE_REFERENCE_M` has the 100 m corridor and the office maps). With 30 cm
/// it ends 0.50 m long (true 34.444 m, slam 34.945 m, odometry 34.710 m): the odometry
/// calibration learns from registrations that hardly constrain the distance along a corridor
/// (without it, +0.215 m against odometry's +0.265 m), so the upper bound is loose.
#[test]
fn a_noisier_laser_does_not_shorten_the_corridor() {
    let (world, start) = corridor_start();
    let centre_y_m = start.y_m;
    let end = WorldPoint::new(start.x_m + 35.0, centre_y_m);
    let config = TrialConfig::resolve(
        &TrialFile::from_toml("[laser]\nrange_noise_sigma_m = 0.02\n[slam]\nloop_closure = false\n").unwrap(),
    )
    .expect("a valid configuration");
    assert_eq!(config.localization.slam.normal_radius_m, 0.3, "the radius derived for a 2 cm laser");
    let run = drive_path_with_laser(
        &world,
        start,
        &[vec![start.position(), end]],
        DriveConfig::default(),
        config.laser,
        &config.localization,
        1500,
    );
    let (truth, estimate) = (run.truth.last().expect("ticks"), run.estimate.last().expect("ticks"));
    let along_m = (estimate.x_m - start.x_m) - (truth.x_m - start.x_m);
    let across_m = estimate.y_m - truth.y_m;
    println!(
        "noisy corridor: true {:.3} m, slam {:.3} m along, {across_m:+.3} m across, odometry {:.3}",
        truth.x_m - start.x_m,
        estimate.x_m - start.x_m,
        run.odometry.last().unwrap().x_m - start.x_m
    );
    assert!(truth.x_m - start.x_m > 34.0, "the robot drove only {:.2} m", truth.x_m - start.x_m);
    assert!(along_m >= -0.3, "slam shortened the corridor by {:.3} m", -along_m);
    assert!(along_m <= 0.6, "slam lengthened the corridor by {along_m:.3} m");
    assert!(across_m.abs() <= 0.1, "slam is {across_m:+.3} m off across the corridor");
}
