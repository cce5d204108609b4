//! Localization's messages: the [`PoseEstimate`], and the [`MapUpdate`] by which every replica keeps its
//! reflection grid identical to the owner's ([`ScanInsertion`]s, [`RebasedInsertion`]s after a loop
//! closure, [`CellUpdate`]s).

use super::{Scan, Tick};
use crate::geometry::Pose2;
use crate::grid::CellCounts;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The localization's (or SLAM's) estimate of the robot pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseEstimate {
    pub tick: Tick,
    pub pose_in_map: Pose2,
    /// Ticks so far (this one included) whose scan registration failed its quality test, so that
    /// the pose fell back to the odometry prediction. Always 0 with truth localization.
    pub registration_failures: u64,
}

/// One cell's new counts. Counts are absolute, not increments, so applying an update twice is
/// harmless.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellUpdate {
    pub flat_index: u32,
    pub counts: CellCounts,
}

/// A scan that the map owner integrated at a pose. Every reflection-grid replica integrates it
/// with the same ray model ([`crate::mapping::integrate_scan`]) and so stays identical to the
/// owner's grid: about 0.8 kB per tick instead of the ~10⁴ cells that one scan touches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanInsertion {
    pub sensor_pose_in_map: Pose2,
    /// Shared, not copied, by the message and every replica's history in one process (the same
    /// bytes on the wire as a plain `Scan`): a trial's history is about 0.8 kB per tick.
    pub scan: Arc<Scan>,
}

/// A scan inserted at an earlier tick, moved to a corrected pose: after a loop closure the SLAM
/// back end corrects the poses of past insertions, and every replica takes back what the
/// insertion of tick `tick` added (the counts are integers, so nothing is left of it) and
/// integrates the same scan again at `sensor_pose_in_map`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RebasedInsertion {
    pub tick: Tick,
    pub sensor_pose_in_map: Pose2,
}

/// What changed in the map during one tick, applied in this order: past insertions moved to
/// corrected poses (`rebase`, in ascending tick order; empty except after a loop closure), the
/// scans inserted this tick, then cells set outright (for corrections that are not scan
/// insertions). The grid geometry is fixed for a trial and known to every node from the trial
/// configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MapUpdate {
    pub tick: Tick,
    pub rebase: Vec<RebasedInsertion>,
    pub insertions: Vec<ScanInsertion>,
    pub cells: Vec<CellUpdate>,
}
