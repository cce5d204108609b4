//! [`TrajectoryRecorder`]: the trajectory tick by tick ([`TrajectoryRow`]: true pose and estimate), the
//! distance travelled by the true pose (the path length of Holz et al. 2010, sec. 3.1) and its SHA-256.

use crate::geometry::Pose2;
use crate::message::Tick;
use serde::Serialize;
use sha2::{Digest, Sha256};

/// One tick of the trajectory: the true pose and the robot's estimate of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryRow {
    pub tick: Tick,
    pub true_pose_in_world: Pose2,
    pub pose_in_map: Pose2,
}

/// Collects the trajectory, its length and its fingerprint: SHA-256 over, per tick, the tick
/// (u64 little-endian) and the true `x_m`, `y_m`, `theta_rad` (f64 bit patterns, little-endian).
#[derive(Default)]
pub struct TrajectoryRecorder {
    rows: Vec<TrajectoryRow>,
    path_length_m: f64,
    hasher: Sha256,
}

impl TrajectoryRecorder {
    pub fn push(&mut self, row: TrajectoryRow) {
        if let Some(last) = self.rows.last() {
            self.path_length_m +=
                last.true_pose_in_world.position().distance_m(row.true_pose_in_world.position());
        }
        self.hasher.update(row.tick.to_le_bytes());
        let p = row.true_pose_in_world;
        for v in [p.x_m, p.y_m, p.theta_rad] {
            self.hasher.update(v.to_bits().to_le_bytes());
        }
        self.rows.push(row);
    }

    /// Distance travelled by the true pose, metres.
    pub fn path_length_m(&self) -> f64 {
        self.path_length_m
    }

    pub fn rows(&self) -> &[TrajectoryRow] {
        &self.rows
    }

    /// Hex SHA-256 of the true poses so far.
    pub fn sha256_hex(&self) -> String {
        let digest = self.hasher.clone().finalize();
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }
}
