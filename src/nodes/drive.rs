//! [`DriveNode`]: the simulated differential drive of Holz et al. 2010, sec. 3.1 (path follower, unicycle
//! kinematics under velocity and acceleration limits, a circular footprint the world stops, noisy wheel
//! odometry, [`OdometryNoise`]), configured by [`DriveConfig`].

use super::path_follower::{PathFollower, PathFollowerConfig};
use super::rng_stream;
use crate::geometry::{Pose2, normalize_angle_rad};
use crate::message::{
    ExplorerState, ExplorerStatus, Odometry, Path, PoseEstimate, Tick, TruePose, VelocityCommand,
};
use crate::world::{FootprintCollider, World};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Default footprint radius, 0.2 m (a Pioneer-class base).
pub const FOOTPRINT_RADIUS_DEFAULT_M: f64 = 0.2;
/// Default top speed, 0.5 m/s (typical of the indoor differential drives of the paper's era).
pub const V_MAX_DEFAULT_M_S: f64 = 0.5;
/// Default top turn rate, 1.5 rad/s.
pub const OMEGA_MAX_DEFAULT_RAD_S: f64 = 1.5;
/// Default linear acceleration limit, 1.0 m/s².
pub const ACCEL_MAX_DEFAULT_M_S2: f64 = 1.0;
/// Default angular acceleration limit, 3.0 rad/s².
pub const ANGULAR_ACCEL_MAX_DEFAULT_RAD_S2: f64 = 3.0;

/// Default σ of the odometry distance error: 2 % of the distance travelled (typical of the
/// Pioneer-class differential drives of the paper's era; issue 4's suggested default).
pub const ODOM_TRANSLATION_SIGMA_DEFAULT_FRAC: f64 = 0.02;
/// Default systematic distance error: 1 %, a wheel radius off by a millimetre in ten.
pub const ODOM_TRANSLATION_BIAS_DEFAULT_FRAC: f64 = 0.01;
/// Default σ of the heading drift: 1 degree per metre travelled.
pub const ODOM_ROTATION_SIGMA_DEFAULT_DEG_PER_M: f64 = 1.0;
/// Default σ of the heading error on turns: 1 % of the rotation.
pub const ODOM_ROTATION_SIGMA_DEFAULT_FRAC: f64 = 0.01;
/// Default systematic heading drift: 0.25 degree per metre (an effective wheel base off by ~0.2 %).
pub const ODOM_ROTATION_BIAS_DEFAULT_DEG_PER_M: f64 = 0.25;

/// Wheel-odometry error, drawn per tick from the trial's drive stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryNoise {
    /// σ of the distance error, as a fraction of the distance travelled in the tick.
    pub translation_sigma_frac: f64,
    /// Systematic distance error, as a fraction of the distance travelled (wheel radius error).
    pub translation_bias_frac: f64,
    /// σ of the heading error per metre travelled, radians per metre.
    pub rotation_sigma_rad_per_m: f64,
    /// σ of the heading error as a fraction of the rotation in the tick.
    pub rotation_sigma_frac: f64,
    /// Systematic heading drift per metre travelled (wheel base error), radians per metre.
    pub rotation_bias_rad_per_m: f64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        Self {
            translation_sigma_frac: ODOM_TRANSLATION_SIGMA_DEFAULT_FRAC,
            translation_bias_frac: ODOM_TRANSLATION_BIAS_DEFAULT_FRAC,
            rotation_sigma_rad_per_m: ODOM_ROTATION_SIGMA_DEFAULT_DEG_PER_M.to_radians(),
            rotation_sigma_frac: ODOM_ROTATION_SIGMA_DEFAULT_FRAC,
            rotation_bias_rad_per_m: ODOM_ROTATION_BIAS_DEFAULT_DEG_PER_M.to_radians(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriveConfig {
    pub footprint_radius_m: f64,
    pub v_max_m_s: f64,
    pub omega_max_rad_s: f64,
    pub accel_max_m_s2: f64,
    pub angular_accel_max_rad_s2: f64,
    pub follower: PathFollowerConfig,
    pub odometry_noise: OdometryNoise,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            footprint_radius_m: FOOTPRINT_RADIUS_DEFAULT_M,
            v_max_m_s: V_MAX_DEFAULT_M_S,
            omega_max_rad_s: OMEGA_MAX_DEFAULT_RAD_S,
            accel_max_m_s2: ACCEL_MAX_DEFAULT_M_S2,
            angular_accel_max_rad_s2: ANGULAR_ACCEL_MAX_DEFAULT_RAD_S2,
            follower: PathFollowerConfig::default(),
            odometry_noise: OdometryNoise::default(),
        }
    }
}

/// What the drive publishes at the end of tick `k`: the command it executed during the tick, and
/// the true pose and odometry at the start of tick `k + 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveOutput {
    pub command: VelocityCommand,
    pub true_pose: TruePose,
    pub odometry: Odometry,
}

/// The simulated differential drive: a path follower, unicycle kinematics with velocity and
/// acceleration limits, a circular footprint that the world's geometry stops, and noisy odometry.
pub struct DriveNode {
    config: DriveConfig,
    dt_s: f64,
    collider: FootprintCollider,
    follower: PathFollower,
    path_revision: u32,
    tick: Tick,
    true_pose: Pose2,
    odom_pose: Pose2,
    linear_m_s: f64,
    angular_rad_s: f64,
    blocked_moves: u64,
    rng: ChaCha8Rng,
}

impl DriveNode {
    pub fn new(config: DriveConfig, dt_s: f64, world: &Arc<World>, start: Pose2, seed: u64) -> Self {
        Self {
            config,
            dt_s,
            collider: FootprintCollider::new(world),
            follower: PathFollower::new(config.follower),
            path_revision: 0,
            tick: 0,
            true_pose: start,
            odom_pose: start,
            linear_m_s: 0.0,
            angular_rad_s: 0.0,
            blocked_moves: 0,
            rng: rng_stream::rng(seed, rng_stream::DRIVE),
        }
    }

    /// The true pose and odometry of tick 0, before any step.
    pub fn initial_outputs(&self) -> (TruePose, Odometry) {
        (
            TruePose { tick: self.tick, true_pose_in_world: self.true_pose },
            Odometry { tick: self.tick, pose_in_odom: self.odom_pose },
        )
    }

    /// Moves that the world's geometry stopped short or deflected (slid along an obstacle).
    pub fn blocked_moves(&self) -> u64 {
        self.blocked_moves
    }

    /// Runs tick `k`: takes the pose estimate and explorer status of tick `k` (and the new path, if
    /// the explorer sent one), drives for `dt_s` and returns the outputs.
    pub fn step(
        &mut self,
        estimate: &PoseEstimate,
        status: &ExplorerStatus,
        new_path: Option<&Path>,
    ) -> DriveOutput {
        if let Some(path) = new_path
            && path.revision > self.path_revision
        {
            self.path_revision = path.revision;
            self.follower.set_path(path.waypoints_in_map.clone());
        }
        if status.state != ExplorerState::Exploring {
            self.follower.clear();
        }
        let (v_wanted, w_wanted) =
            self.follower.command(estimate.pose_in_map, self.config.v_max_m_s, self.config.omega_max_rad_s);
        let dv = self.config.accel_max_m_s2 * self.dt_s;
        let dw = self.config.angular_accel_max_rad_s2 * self.dt_s;
        let v = (self.linear_m_s + (v_wanted - self.linear_m_s).clamp(-dv, dv))
            .clamp(-self.config.v_max_m_s, self.config.v_max_m_s);
        let w = (self.angular_rad_s + (w_wanted - self.angular_rad_s).clamp(-dw, dw))
            .clamp(-self.config.omega_max_rad_s, self.config.omega_max_rad_s);
        let command = VelocityCommand { tick: self.tick, linear_m_s: v, angular_rad_s: w };

        let before = self.true_pose;
        let mut after = integrate_unicycle(before, v, w, self.dt_s);
        let fraction = self.collider.sweep_footprint(
            before.position(),
            after.position(),
            self.config.footprint_radius_m,
        );
        if fraction < 1.0 {
            self.blocked_moves += 1;
            self.follower.note_blocked();
        }
        let fraction = if fraction < 1.0 { self.slide(before, &mut after) } else { fraction };
        if fraction < 1.0 {
            after.x_m = before.x_m + fraction * (after.x_m - before.x_m);
            after.y_m = before.y_m + fraction * (after.y_m - before.y_m);
            self.linear_m_s = 0.0;
        } else {
            self.linear_m_s = v;
        }
        self.angular_rad_s = w;
        self.true_pose = after;
        self.odom_pose = self.odom_pose.compose(self.noisy_increment(before.between(after)));
        self.tick += 1;
        DriveOutput {
            command,
            true_pose: TruePose { tick: self.tick, true_pose_in_world: self.true_pose },
            odometry: Odometry { tick: self.tick, pose_in_odom: self.odom_pose },
        }
    }

    /// A blocked move slides along the obstacle instead, like a bumper reaction: the motion
    /// rotated by up to ±90° and shortened by the cosine of the rotation, first one that is free
    /// all the way. Returns 1 (and moves `after`) when one is found, else the blocked fraction.
    fn slide(&self, before: Pose2, after: &mut Pose2) -> f64 {
        let radius_m = self.config.footprint_radius_m;
        let (dx, dy) = (after.x_m - before.x_m, after.y_m - before.y_m);
        for k in [1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 4.0, -4.0] {
            let angle = k * std::f64::consts::FRAC_PI_8;
            let (s, c) = angle.sin_cos();
            let to = crate::geometry::WorldPoint::new(
                before.x_m + c * (c * dx - s * dy),
                before.y_m + c * (s * dx + c * dy),
            );
            if self.collider.sweep_footprint(before.position(), to, radius_m) >= 1.0 {
                after.x_m = to.x_m;
                after.y_m = to.y_m;
                return 1.0;
            }
        }
        self.collider.sweep_footprint(before.position(), after.position(), radius_m)
    }

    fn noisy_increment(&mut self, delta: Pose2) -> Pose2 {
        let n = self.config.odometry_noise;
        let distance_m = delta.x_m.hypot(delta.y_m);
        let mut gauss = || -> f64 { self.rng.sample(StandardNormal) };
        let scale = 1.0 + n.translation_bias_frac + n.translation_sigma_frac * gauss();
        let dtheta = delta.theta_rad * (1.0 + n.rotation_sigma_frac * gauss())
            + distance_m * (n.rotation_bias_rad_per_m + n.rotation_sigma_rad_per_m * gauss());
        Pose2::new(delta.x_m * scale, delta.y_m * scale, normalize_angle_rad(dtheta))
    }
}

/// Exact unicycle motion over `dt_s` at constant `v` and `w`.
fn integrate_unicycle(p: Pose2, v: f64, w: f64, dt_s: f64) -> Pose2 {
    let theta1 = p.theta_rad + w * dt_s;
    let (dx, dy) = if w.abs() < 1e-9 {
        (v * dt_s * p.theta_rad.cos(), v * dt_s * p.theta_rad.sin())
    } else {
        let r = v / w;
        (r * (theta1.sin() - p.theta_rad.sin()), -r * (theta1.cos() - p.theta_rad.cos()))
    };
    Pose2::new(p.x_m + dx, p.y_m + dy, normalize_angle_rad(theta1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unicycle_arc_is_exact() {
        let p = integrate_unicycle(Pose2::new(0.0, 0.0, 0.0), 1.0, std::f64::consts::PI, 1.0);
        assert!(p.x_m.abs() < 1e-12 && (p.y_m - 2.0 / std::f64::consts::PI).abs() < 1e-12);
    }
}
