use crate::geometry::WorldPoint;
use crate::grid::{GridGeometry, ReflectionGrid};
use crate::mapping::apply_map_update;
use crate::message::{MapUpdate, Odometry, PoseEstimate, Scan, ScanInsertion, TruePose};
use serde::{Deserialize, Serialize};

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

/// What localization publishes every tick: where the robot is, and which map cells changed.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizationOutput {
    pub estimate: PoseEstimate,
    pub map_update: MapUpdate,
}

/// Pass-through localization: takes the simulator's true pose as its estimate, and owns the
/// probabilistic reflection grid (Holz et al. 2010, sec. 2.1), into which it integrates every
/// scan. SLAM replaces this node with the same outputs.
pub struct LocalizationNode {
    grid: ReflectionGrid,
    invalid_readings: u64,
}

impl LocalizationNode {
    pub fn new(geometry: GridGeometry) -> Self {
        Self { grid: ReflectionGrid::new(geometry), invalid_readings: 0 }
    }

    pub fn grid(&self) -> &ReflectionGrid {
        &self.grid
    }

    /// Readings skipped as invalid (NaN, negative, beyond the range maximum).
    pub fn invalid_readings(&self) -> u64 {
        self.invalid_readings
    }

    pub fn step(&mut self, scan: &Scan, _odometry: &Odometry, truth: &TruePose) -> LocalizationOutput {
        let pose_in_map = truth.true_pose_in_world;
        let insertion = ScanInsertion { sensor_pose_in_map: pose_in_map, scan: scan.clone() };
        let map_update = MapUpdate { tick: scan.tick, insertions: vec![insertion], cells: Vec::new() };
        self.invalid_readings += apply_map_update(&mut self.grid, &map_update, |_| {}).invalid_readings;
        LocalizationOutput { estimate: PoseEstimate { tick: scan.tick, pose_in_map }, map_update }
    }
}
