//! [`LocalizationNode`]: owns the reflection grid (Holz et al. 2010, sec. 2.1) and publishes each tick's
//! [`PoseEstimate`] and [`MapUpdate`], the pose passed through from the truth or registered by ICP SLAM
//! ([`LocalizationMode`]); [`MapConfig`] sizes the map.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{GridGeometry, ReflectionGrid};
use crate::mapping::MapReplica;
use crate::message::{MapUpdate, Odometry, PoseEstimate, RebasedInsertion, Scan, ScanInsertion, TruePose};
use crate::slam::{Registration, Slam, SlamConfig, SlamStats};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Default cell size of the reflection grid, 5 cm.
pub const CELL_SIZE_DEFAULT_M: f64 = 0.05;
/// Default margin of unknown cells around the world's bounding box, so that returns from walls on
/// the world's border land inside the map.
pub const MAP_MARGIN_DEFAULT_M: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapConfig {
    pub resolution_m: f64,
    pub margin_m: f64,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self { resolution_m: CELL_SIZE_DEFAULT_M, margin_m: MAP_MARGIN_DEFAULT_M }
    }
}

impl MapConfig {
    /// The map's grid for a world whose extent is `[min, max]`.
    pub fn geometry_for(&self, min: WorldPoint, max: WorldPoint) -> GridGeometry {
        let m = self.margin_m;
        GridGeometry::covering(
            WorldPoint::new(min.x_m - m, min.y_m - m),
            WorldPoint::new(max.x_m + m, max.y_m + m),
            self.resolution_m,
        )
    }
}

/// Where the pose estimate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LocalizationMode {
    /// The simulator's true pose, passed through (the idealised robot of the paper's comparison).
    Truth,
    /// ICP scan-to-map registration on noisy odometry (Holz et al. 2010, sec. 2.1).
    #[default]
    Slam,
}

impl LocalizationMode {
    pub fn as_str(self) -> &'static str {
        match self {
            LocalizationMode::Truth => "truth",
            LocalizationMode::Slam => "slam",
        }
    }
}

impl std::fmt::Display for LocalizationMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A localization mode's name that is neither `truth` nor `slam`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown localization '{0}' (known: truth, slam)")]
pub struct UnknownLocalization(pub String);

impl std::str::FromStr for LocalizationMode {
    type Err = UnknownLocalization;
    fn from_str(s: &str) -> Result<Self, UnknownLocalization> {
        match s {
            "truth" => Ok(LocalizationMode::Truth),
            "slam" => Ok(LocalizationMode::Slam),
            other => Err(UnknownLocalization(other.to_string())),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct LocalizationConfig {
    pub mode: LocalizationMode,
    pub slam: SlamConfig,
    /// Beams per scan that the sensor is configured for; a scan with another count is skipped.
    pub beam_count: usize,
}

impl LocalizationConfig {
    /// Whether map replicas must keep every insertion: only a SLAM with loop closure rebases.
    pub fn keeps_scan_history(&self) -> bool {
        self.mode == LocalizationMode::Slam && self.slam.loop_closure.enabled
    }
}

/// What localization publishes every tick: where the robot is, and which map cells changed.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizationOutput {
    pub estimate: PoseEstimate,
    pub map_update: MapUpdate,
}

/// What localization counted over a trial.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LocalizationStats {
    /// Readings skipped as invalid (NaN, negative, -inf, finite beyond the range maximum).
    pub invalid_readings: u64,
    /// SLAM only: registrations, their failures, skipped scans and ICP times.
    pub slam: Option<SlamStats>,
}

/// Localization: owns the probabilistic reflection grid (Holz et al. 2010, sec. 2.1) and publishes
/// the pose at which it inserted each scan. With [`LocalizationMode::Truth`] the pose is the
/// simulator's; with [`LocalizationMode::Slam`] it is the ICP registration of the scan against
/// the point-cloud map, starting from the odometry prediction. A scan whose registration fails
/// its quality test is not inserted, so one bad scan never corrupts the map.
pub struct LocalizationNode {
    grid: MapReplica,
    mode: LocalizationMode,
    /// Only with [`LocalizationMode::Slam`] (its point map's bucket index is 4 bytes per map cell).
    slam: Option<Slam>,
    invalid_readings: u64,
}

impl LocalizationNode {
    pub fn new(config: &LocalizationConfig, geometry: GridGeometry) -> Self {
        Self {
            grid: MapReplica::new(ReflectionGrid::new(geometry), config.keeps_scan_history()),
            mode: config.mode,
            slam: (config.mode == LocalizationMode::Slam)
                .then(|| Slam::new(config.slam, config.beam_count, geometry)),
            invalid_readings: 0,
        }
    }

    pub fn grid(&self) -> &ReflectionGrid {
        self.grid.grid()
    }

    /// The reflection grid, the node consumed (the SLAM state freed with it).
    pub fn into_grid(self) -> ReflectionGrid {
        self.grid.into_grid()
    }

    pub fn mode(&self) -> LocalizationMode {
        self.mode
    }

    pub fn stats(&self) -> LocalizationStats {
        LocalizationStats {
            invalid_readings: self.invalid_readings,
            slam: self.slam.as_ref().map(Slam::stats),
        }
    }

    /// `truth` is read only in [`LocalizationMode::Truth`].
    pub fn step(&mut self, scan: &Scan, odometry: &Odometry, truth: &TruePose) -> LocalizationOutput {
        // One copy of the scan, shared by the insertion history and the SLAM's keyframes.
        let shared = Arc::new(scan.clone());
        let (pose_in_map, insert): (Pose2, bool) = match self.slam.as_mut() {
            None => (truth.true_pose_in_world, scan.has_usable_header()),
            Some(slam) => match slam.step_shared(&shared, odometry) {
                Registration::Accepted(p) => (p, true),
                Registration::Rejected(p) => (p, false),
                Registration::NoReturns(p) => (p, true),
            },
        };
        let insertions = if insert {
            vec![ScanInsertion { sensor_pose_in_map: pose_in_map, scan: shared }]
        } else {
            Vec::new()
        };
        let rebase = self
            .slam
            .as_mut()
            .map(Slam::take_rebase)
            .unwrap_or_default()
            .into_iter()
            .map(|(tick, sensor_pose_in_map)| RebasedInsertion { tick, sensor_pose_in_map })
            .collect();
        let map_update = MapUpdate { tick: scan.tick, rebase, insertions, cells: Vec::new() };
        self.invalid_readings += self.grid.apply(&map_update, |_| {}).invalid_readings;
        let registration_failures = self.slam.as_ref().map_or(0, Slam::registration_failures);
        let estimate = PoseEstimate { tick: scan.tick, pose_in_map, registration_failures };
        LocalizationOutput { estimate, map_update }
    }
}
