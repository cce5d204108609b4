//! [`FirstRegistration`]: how far the estimate dead-reckoned before the map was anchored, and the
//! heading uncertainty it took from there.
//!
//! The map frame is the start pose. Until a scan sees enough to register against (a start in a
//! hall wider than the laser's range: no returns, then a few far ones) the estimate follows the
//! odometry, and the map is drawn from those poses. Whatever heading error the odometry collects
//! then stays for good: every later scan is registered against walls mapped with it, so no scan
//! can tell it, and a wall `r` metres from the start is drawn `r · error` off. Turning on the
//! spot is no exception (the odometry's turns are noisy too). The map is anchored by the first
//! scan of at least `min_correspondences` returns into the empty map (at the start pose, as
//! usual, or later), or else by the first registration that passes the quality test in full.
//! The figures say how much of a trial's trajectory error is of this kind: the odometry model's
//! heading standard deviation at that scan, propagated from an exact start pose as the SLAM's
//! own uncertainty is (the bias counted as noise).

use super::PoseUncertainty;
use super::config::OdometryModel;
use crate::geometry::Pose2;
use crate::message::Tick;
use serde::{Deserialize, Serialize};

/// The scan that anchored the map, and what the odometry did before it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FirstRegistration {
    /// The tick of the scan that anchored the map (0 for a start that sees enough).
    pub tick: Tick,
    /// The distance (by odometry) and the turn, summed over absolute increments, before it.
    pub travelled_m: f64,
    pub turned_deg: f64,
    /// The odometry model's heading standard deviation at that scan, from an exact start: a
    /// heading error of this order is in the map for good (module docs).
    pub heading_sigma_deg: f64,
}

/// Accumulates the odometry increments until the map is anchored.
#[derive(Debug, Clone)]
pub(super) struct BlindStart {
    uncertainty: PoseUncertainty,
    travelled_m: f64,
    turned_rad: f64,
}

impl Default for BlindStart {
    fn default() -> Self {
        Self { uncertainty: PoseUncertainty::exact(), travelled_m: 0.0, turned_rad: 0.0 }
    }
}

impl BlindStart {
    /// One more odometry `increment` (robot frame) from `pose`.
    pub(super) fn add(&mut self, pose: Pose2, increment: Pose2, model: &OdometryModel) {
        self.uncertainty = self.uncertainty.predict(pose, increment, model);
        self.travelled_m += increment.x_m.hypot(increment.y_m);
        self.turned_rad += increment.theta_rad.abs();
    }

    /// The figures at the anchoring scan, scanned at `tick`.
    pub(super) fn at(&self, tick: Tick) -> FirstRegistration {
        FirstRegistration {
            tick,
            travelled_m: self.travelled_m,
            turned_deg: self.turned_rad.to_degrees(),
            heading_sigma_deg: self.uncertainty.covariance()[(2, 2)].max(0.0).sqrt().to_degrees(),
        }
    }
}
