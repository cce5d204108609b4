//! What the simulation publishes: the robot's [`TruePose`], one laser [`Scan`] in the robot frame (REP 117
//! readings) and wheel [`Odometry`].

use super::Tick;
use crate::geometry::Pose2;
use serde::{Deserialize, Serialize};

/// The simulated robot's true pose, from the drive (the simulator's ground truth). Only the
/// sensor simulation, pass-through localization and the evaluation may read it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruePose {
    pub tick: Tick,
    pub true_pose_in_world: Pose2,
}

/// One laser scan, in the robot frame. Beam `i` points at `angle_min_rad + i · angle_increment_rad`.
/// Readings follow REP 117: a finite value in `[0, range_max_m]` is a return, `+inf` means no return
/// within `range_max_m`, NaN is an invalid reading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    pub tick: Tick,
    pub angle_min_rad: f64,
    pub angle_increment_rad: f64,
    pub range_max_m: f32,
    pub ranges_m: Vec<f32>,
}

impl Scan {
    /// Whether the scan's header can place its beams: finite angles and a finite, positive range
    /// maximum. A scan without it is skipped whole; its readings mean nothing.
    pub fn has_usable_header(&self) -> bool {
        self.angle_min_rad.is_finite()
            && self.angle_increment_rad.is_finite()
            && self.range_max_m.is_finite()
            && self.range_max_m > 0.0
    }

    pub fn beam_angle_rad(&self, beam: usize) -> f64 {
        self.angle_min_rad + beam as f64 * self.angle_increment_rad
    }
}

/// Wheel odometry: the robot's pose integrated from (noisy) wheel motion, in the odometry frame
/// (which starts equal to the map frame and drifts).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub tick: Tick,
    pub pose_in_odom: Pose2,
}
