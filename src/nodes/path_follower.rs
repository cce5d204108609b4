//! A non-linear path-following controller for a differential drive: pure pursuit of a carrot point
//! a look-ahead distance along the path, turning in place first when the carrot lies far to the
//! side, and slowing down on the approach to the final waypoint.

use crate::geometry::{Pose2, WorldPoint, normalize_angle_rad};
use serde::{Deserialize, Serialize};

/// Look-ahead distance of the carrot point: short enough that cutting a right-angle corner stays
/// well inside the explorer's 0.30 m clearance band (the cut is about 0.3 × look-ahead).
pub const LOOKAHEAD_DEFAULT_M: f64 = 0.25;
/// Look-ahead after a blocked move: one map cell, so the robot keeps to the planned path.
pub const TIGHT_LOOKAHEAD_M: f64 = 0.05;
/// How long tight following lasts after a blocked move: 2 s at 10 Hz.
pub const TIGHT_FOLLOWING_TICKS: u32 = 20;
/// The path is done when the robot is this close to its last waypoint.
pub const ARRIVAL_TOLERANCE_DEFAULT_M: f64 = 0.05;
/// Above this heading error the robot turns in place before driving (60°).
pub const TURN_IN_PLACE_DEFAULT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Proportional gain of the heading loop while turning in place, 1/s.
pub const HEADING_GAIN_DEFAULT: f64 = 2.0;
/// Distance over which the robot slows down towards the last waypoint.
pub const SLOWDOWN_DEFAULT_M: f64 = 0.3;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathFollowerConfig {
    pub lookahead_m: f64,
    pub arrival_tolerance_m: f64,
    pub turn_in_place_rad: f64,
    pub heading_gain: f64,
    pub slowdown_m: f64,
}

impl Default for PathFollowerConfig {
    fn default() -> Self {
        Self {
            lookahead_m: LOOKAHEAD_DEFAULT_M,
            arrival_tolerance_m: ARRIVAL_TOLERANCE_DEFAULT_M,
            turn_in_place_rad: TURN_IN_PLACE_DEFAULT_RAD,
            heading_gain: HEADING_GAIN_DEFAULT,
            slowdown_m: SLOWDOWN_DEFAULT_M,
        }
    }
}

/// The controller's state: the path and how far along it the robot has come.
#[derive(Debug, Clone, Default)]
pub struct PathFollower {
    config: PathFollowerConfig,
    waypoints: Vec<WorldPoint>,
    /// Index of the waypoint segment the robot is on (monotonically increasing).
    progress: usize,
    /// Ticks left of tight following after a blocked move.
    tight_ticks: u32,
}

impl PathFollower {
    pub fn new(config: PathFollowerConfig) -> Self {
        Self { config, waypoints: Vec::new(), progress: 0, tight_ticks: 0 }
    }

    pub fn set_path(&mut self, waypoints: Vec<WorldPoint>) {
        self.waypoints = waypoints;
        self.progress = 0;
    }

    pub fn clear(&mut self) {
        self.waypoints.clear();
        self.progress = 0;
    }

    pub fn is_idle(&self) -> bool {
        self.waypoints.is_empty()
    }

    /// The desired `(linear_m_s, angular_rad_s)` for a robot at `pose_in_map`, before the drive's
    /// velocity and acceleration limits. Returns zero and drops the path on arrival.
    pub fn command(&mut self, pose_in_map: Pose2, v_max_m_s: f64, omega_max_rad_s: f64) -> (f64, f64) {
        let Some(&last) = self.waypoints.last() else {
            return (0.0, 0.0);
        };
        let here = pose_in_map.position();
        let to_goal_m = here.distance_m(last);
        if to_goal_m <= self.config.arrival_tolerance_m {
            self.clear();
            return (0.0, 0.0);
        }
        self.advance_progress(here);
        let carrot = self.carrot(here);
        self.tight_ticks = self.tight_ticks.saturating_sub(1);
        let local = pose_in_map.between(Pose2::new(carrot.x_m, carrot.y_m, 0.0));
        let heading_error = local.y_m.atan2(local.x_m);
        if heading_error.abs() > self.config.turn_in_place_rad {
            let omega = (self.config.heading_gain * heading_error).clamp(-omega_max_rad_s, omega_max_rad_s);
            return (0.0, omega);
        }
        let slow = (to_goal_m / self.config.slowdown_m).clamp(0.2, 1.0);
        let v = v_max_m_s * heading_error.cos() * slow;
        // Pure pursuit: the arc through the carrot has curvature 2·sin(α)/d.
        let d = (local.x_m * local.x_m + local.y_m * local.y_m).sqrt().max(1e-6);
        let mut omega = 2.0 * v * heading_error.sin() / d;
        if omega.abs() > omega_max_rad_s {
            // Keep the arc, slow down along it.
            let scale = omega_max_rad_s / omega.abs();
            omega *= scale;
            return (v * scale, normalize_angle_rad(omega));
        }
        (v, omega)
    }

    /// Moves `progress` to the closest segment ahead of the current one (never backwards).
    fn advance_progress(&mut self, here: WorldPoint) {
        let n = self.waypoints.len();
        let mut best = self.progress;
        let mut best_d = f64::INFINITY;
        let window_end = (self.progress + 20).min(n.saturating_sub(1));
        for i in self.progress..=window_end {
            let d = here.distance_m(self.waypoints[i]);
            if d < best_d {
                best_d = d;
                best = i;
            }
        }
        self.progress = best;
    }

    /// After a blocked move: follow the path tightly for a while. The planner keeps the path
    /// where the footprint fits; cutting its corners, as a look-ahead does, is what runs the robot
    /// into what it passes close to (furniture legs in an escape from a tight spot, say).
    pub fn note_blocked(&mut self) {
        self.tight_ticks = TIGHT_FOLLOWING_TICKS;
    }

    fn lookahead_m(&self) -> f64 {
        if self.tight_ticks > 0 {
            TIGHT_LOOKAHEAD_M.min(self.config.lookahead_m)
        } else {
            self.config.lookahead_m
        }
    }

    /// The first waypoint at least the look-ahead distance away, or the last one.
    fn carrot(&self, here: WorldPoint) -> WorldPoint {
        let lookahead_m = self.lookahead_m();
        for &w in &self.waypoints[self.progress..] {
            if here.distance_m(w) >= lookahead_m {
                return w;
            }
        }
        self.waypoints[self.waypoints.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_straight_path_and_arrives() {
        let mut f = PathFollower::new(PathFollowerConfig::default());
        f.set_path((0..=40).map(|i| WorldPoint::new(i as f64 * 0.05, 0.0)).collect());
        let mut pose = Pose2::new(0.0, 0.05, 0.0);
        for _ in 0..200 {
            let (v, w) = f.command(pose, 0.5, 1.5);
            pose = pose.compose(Pose2::new(v * 0.1, 0.0, w * 0.1));
            if f.is_idle() {
                break;
            }
        }
        assert!(f.is_idle(), "did not arrive: {pose:?}");
        assert!(pose.position().distance_m(WorldPoint::new(2.0, 0.0)) < 0.1);
    }

    #[test]
    fn turns_in_place_when_goal_is_behind() {
        let mut f = PathFollower::new(PathFollowerConfig::default());
        f.set_path(vec![WorldPoint::new(0.0, 0.0), WorldPoint::new(-1.0, 0.0)]);
        let (v, w) = f.command(Pose2::new(0.0, 0.0, 0.0), 0.5, 1.5);
        assert_eq!(v, 0.0);
        assert!(w.abs() > 0.0);
    }
}
