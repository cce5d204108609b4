//! [`LocalizationNode`]: keeps the reflection grid (Holz et al. 2010, sec. 2.1) and publishes each tick's
//! [`PoseEstimate`] and [`MapUpdate`], the pose passed through from the truth or registered by ICP SLAM
//! ([`LocalizationMode`]); [`MapConfig`] sizes the map.

use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{GridGeometry, ReflectionGrid};
use crate::mapping::{MapReplica, invalid_readings};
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

/// Localization: keeps the probabilistic reflection grid (Holz et al. 2010, sec. 2.1) and publishes
/// the pose at which it inserted each scan. With [`LocalizationMode::Truth`] the pose is the
/// simulator's; with [`LocalizationMode::Slam`] it is the ICP registration of the scan against
/// the point-cloud map, starting from the odometry prediction. A scan whose registration fails
/// its quality test is not inserted, so one bad scan never corrupts the map.
pub struct LocalizationNode {
    /// `None` for a runtime that keeps the map elsewhere (see [`Self::without_grid`]).
    grid: Option<MapReplica>,
    mode: LocalizationMode,
    /// Only with [`LocalizationMode::Slam`] (its point map's bucket index is 4 bytes per map cell).
    slam: Option<Slam>,
    invalid_readings: u64,
}

impl LocalizationNode {
    pub fn new(config: &LocalizationConfig, geometry: GridGeometry) -> Self {
        Self {
            grid: Some(MapReplica::new(ReflectionGrid::new(geometry), config.keeps_scan_history())),
            ..Self::without_grid(config, geometry)
        }
    }

    /// The node without a grid of its own: for a runtime in which another node's replica of the
    /// same map updates is at hand. The in-process runtime reads the explorer's, which applies
    /// every [`MapUpdate`] this node publishes, in order, with the same ray model, so it is this
    /// grid cell for cell; keeping both integrated every scan twice (two fifths of a hospital
    /// trial's time) and held two grids (7–8 MiB of peak memory on `ipa_office_g` with SLAM).
    pub fn without_grid(config: &LocalizationConfig, geometry: GridGeometry) -> Self {
        Self {
            grid: None,
            mode: config.mode,
            slam: (config.mode == LocalizationMode::Slam)
                .then(|| Slam::new(config.slam, config.beam_count, geometry)),
            invalid_readings: 0,
        }
    }

    /// The reflection grid (`None` for a node made [`Self::without_grid`]).
    pub fn grid(&self) -> Option<&ReflectionGrid> {
        self.grid.as_ref().map(MapReplica::grid)
    }

    /// The reflection grid, the node consumed (the SLAM state freed with it).
    pub fn into_grid(self) -> Option<ReflectionGrid> {
        self.grid.map(MapReplica::into_grid)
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
        self.invalid_readings += match self.grid.as_mut() {
            Some(grid) => grid.apply(&map_update, |_| {}).invalid_readings,
            None => {
                map_update.insertions.iter().map(|i| invalid_readings(i.sensor_pose_in_map, &i.scan)).sum()
            }
        };
        let registration_failures = self.slam.as_ref().map_or(0, Slam::registration_failures);
        let estimate = PoseEstimate { tick: scan.tick, pose_in_map, registration_failures };
        LocalizationOutput { estimate, map_update }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{TrialConfig, TrialFile};
    use crate::nodes::SensorNode;
    use crate::world::{FreeRule, World};

    /// A 6 × 4 m room of 0.1 m pixels, walled on its border, with a 0.4 m pillar.
    fn room() -> Arc<World> {
        let (w, h) = (60, 40);
        let mut pgm = format!("P2\n{w} {h}\n255\n");
        for y in 0..h {
            for x in 0..w {
                let wall = x == 0
                    || y == 0
                    || x == w - 1
                    || y == h - 1
                    || ((30..34).contains(&x) && (8..12).contains(&y));
                pgm.push_str(if wall { "0 " } else { "254 " });
            }
            pgm.push('\n');
        }
        let yaml = "image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
        Arc::new(World::from_bytes("room", yaml, pgm.as_bytes(), FreeRule::MapServer).unwrap())
    }

    /// A node without a grid publishes what a node with one publishes and counts the same
    /// invalid readings (NaN, negative, `-inf`, beyond the maximum; a whole scan at a non-finite
    /// pose), and a replica that applies its updates is the gridded node's grid cell for cell:
    /// what the in-process runtime, which reads the explorer's replica, relies on. With the true
    /// pose and with SLAM (odometry exact, the robot driving along the room and turning).
    #[test]
    fn a_node_without_a_grid_publishes_what_a_node_with_one_publishes() {
        let world = room();
        for mode in [LocalizationMode::Truth, LocalizationMode::Slam] {
            let mut config = TrialConfig::resolve(&TrialFile::from_toml("").unwrap()).unwrap();
            config.localization.mode = mode;
            let geometry = config.map_geometry(&world);
            let mut sensor = SensorNode::new(config.laser, world.clone(), 3);
            let mut with = LocalizationNode::new(&config.localization, geometry);
            let mut without = LocalizationNode::without_grid(&config.localization, geometry);
            let mut replica =
                MapReplica::new(ReflectionGrid::new(geometry), config.localization.keeps_scan_history());
            let mut invalid_put_in = 0u64;
            for tick in 0..120u64 {
                let t = tick as f64;
                let pose = Pose2::new(1.0 + 0.02 * t, 1.5 + 0.004 * t, (0.01 * t).sin());
                let truth = TruePose { tick, true_pose_in_world: pose };
                let odometry = Odometry { tick, pose_in_odom: pose };
                let mut scan = sensor.step(&truth);
                if tick % 7 == 3 {
                    let n = scan.ranges_m.len();
                    for (k, bad) in
                        [f32::NAN, -0.5, f32::NEG_INFINITY, scan.range_max_m + 1.0].into_iter().enumerate()
                    {
                        scan.ranges_m[(tick as usize * 13 + k * 41) % n] = bad;
                    }
                    invalid_put_in += 4;
                }
                let truth = if tick == 50 && mode == LocalizationMode::Truth {
                    invalid_put_in += scan.ranges_m.len() as u64 - 4 * u64::from(tick % 7 == 3);
                    TruePose { tick, true_pose_in_world: Pose2::new(f64::NAN, 0.0, 0.0) }
                } else {
                    truth
                };
                let (a, b) = (with.step(&scan, &odometry, &truth), without.step(&scan, &odometry, &truth));
                // Compared as text: a NaN reading is not equal to itself.
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{mode:?} tick {tick}");
                replica.apply(&b.map_update, |_| {});
            }
            assert!(without.grid().is_none());
            let grid = with.grid().expect("the node keeps its grid");
            assert!(grid.observed_cells() > 500, "{mode:?}: {} cells observed", grid.observed_cells());
            assert!(replica.grid().counts() == grid.counts(), "{mode:?}: the replica differs");
            assert_eq!(replica.grid().observed_bounds(), grid.observed_bounds(), "{mode:?}");
            let (sa, sb) = (with.stats(), without.stats());
            assert_eq!(sa.invalid_readings, sb.invalid_readings, "{mode:?}");
            if mode == LocalizationMode::Truth {
                assert_eq!(sb.invalid_readings, invalid_put_in);
            } else {
                assert!(sb.slam.is_some_and(|s| s.registrations > 100), "{mode:?}");
            }
        }
    }
}
