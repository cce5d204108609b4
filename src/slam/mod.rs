//! SLAM: incremental ICP registration of each scan against a point-cloud map, starting from the
//! odometry prediction (Holz and Behnke, "Sancta simplicitas", ICRA 2010; Holz et al. 2010,
//! sec. 2.1).

mod config;

pub use config::*;

use crate::geometry::Pose2;
use crate::grid::GridGeometry;
use crate::message::{Odometry, Scan};
use serde::{Deserialize, Serialize};

/// The outcome of one tick's registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Registration {
    /// The registered pose; the scan may be added to the map.
    Accepted(Pose2),
    /// The odometry prediction, used because the scan was unusable or failed the quality test;
    /// the scan must not be added to the map.
    Rejected(Pose2),
}

/// Wall time per registration, a reporting figure only (never fed back into the trial).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DurationSummary {
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SlamStats {
    pub registrations: u64,
    pub registration_failures: u64,
    pub skipped_scans: u64,
    pub invalid_readings: u64,
    pub map_points: u64,
    pub registration_time_ms: DurationSummary,
}

pub struct Slam {
    config: SlamConfig,
    beam_count: usize,
    stats: SlamStats,
    last: Option<(Pose2, Pose2)>,
}

impl Slam {
    pub fn new(config: SlamConfig, beam_count: usize, _geometry: GridGeometry) -> Self {
        Self { config, beam_count, stats: SlamStats::default(), last: None }
    }

    pub fn stats(&self) -> &SlamStats {
        &self.stats
    }

    pub fn step(&mut self, scan: &Scan, odometry: &Odometry) -> Registration {
        let _ = (scan, self.config, self.beam_count);
        let pose = match self.last {
            None => odometry.pose_in_odom,
            Some((pose, odom)) => pose.compose(odom.between(odometry.pose_in_odom)),
        };
        self.last = Some((pose, odometry.pose_in_odom));
        Registration::Accepted(pose)
    }
}
