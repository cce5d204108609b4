//! [`VelocityCommand`]: the differential drive's linear and angular velocity in one tick, in the robot frame.

use super::Tick;
use serde::{Deserialize, Serialize};

/// A velocity command for the differential drive, in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VelocityCommand {
    pub tick: Tick,
    pub linear_m_s: f64,
    pub angular_rad_s: f64,
}
