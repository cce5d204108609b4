//! Bodies that exist only on the wire: the explorer's per-tick output as one message, the trial
//! specification the launcher serves, the start signal, the nodes' final reports and the map
//! snapshot for late joiners.

use super::CodecError;
use crate::config::TrialConfig;
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{CellCounts, GridGeometry, ReflectionGrid};
use crate::message::{ExplorerStatus, Goal, Path, Tick, TrialStatus};
use crate::nodes::LocalizationStats;
use serde::{Deserialize, Serialize};

/// The explorer's output for one tick as one message, so that the drive knows when the inputs of
/// tick `k` are complete: a tick's goal and path travel with its status, never on their own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExplorerTick {
    pub status: ExplorerStatus,
    pub goal: Option<Goal>,
    pub path: Option<Path>,
}

/// What a node needs to join a trial, served by the launcher on `explore/<trial>/<robot>/config`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// Stamped into every header of this run.
    pub run_id: u64,
    pub trial: String,
    pub robot: String,
    /// The checked start pose (the world's own, `--start`, or the widest free cell).
    pub start_pose_in_world: Pose2,
    /// The resolved [`TrialConfig`] as JSON (the `config` object of `summary.json`); floats are
    /// written shortest-round-trip, so every node resolves bit-identical parameters.
    pub config_json: String,
}

impl TrialSpec {
    pub fn new(run_id: u64, trial: &str, robot: &str, start: Pose2, config: &TrialConfig) -> Self {
        Self {
            run_id,
            trial: trial.to_string(),
            robot: robot.to_string(),
            start_pose_in_world: start,
            config_json: serde_json::to_string(config).unwrap_or_default(),
        }
    }

    pub fn config(&self) -> Result<TrialConfig, CodecError> {
        serde_json::from_str(&self.config_json)
            .map_err(|e| CodecError::Body { kind: "TrialSpec.config_json", message: e.to_string() })
    }
}

/// Published once by the launcher when every node's liveliness token is up (so every node has
/// declared its subscribers): the drive then publishes tick 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StartSignal {
    /// Nodes the launcher saw before starting.
    pub nodes: u32,
}

/// Payloads a node rejected, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RejectCounts {
    /// Truncated, garbage, malformed body, trailing bytes, header/body tick mismatch.
    pub undecodable: u64,
    pub wrong_version: u64,
    /// A well-formed payload of another kind than its key carries, or of a kind number this build
    /// does not know.
    #[serde(default)]
    pub wrong_kind: u64,
    /// Another run (another trial, or an earlier run under the same key).
    pub other_run: u64,
    /// A second payload for a tick whose slot was already filled.
    pub duplicate: u64,
    /// A payload for a tick the node already acted on.
    pub stale: u64,
    /// A payload whose tag does not verify under the trial's key: forged, altered, or sealed with
    /// another trial's key (checked right after the header, before anything else).
    #[serde(default)]
    pub unauthenticated: u64,
}

impl RejectCounts {
    pub fn count(&mut self, error: &CodecError) {
        match error {
            CodecError::WrongVersion { .. } => self.wrong_version += 1,
            CodecError::WrongKind { .. } | CodecError::UnknownKind { .. } => self.wrong_kind += 1,
            CodecError::OtherRun { .. } => self.other_run += 1,
            CodecError::Unauthenticated { .. } => self.unauthenticated += 1,
            _ => self.undecodable += 1,
        }
    }

    pub fn total(&self) -> u64 {
        self.undecodable
            + self.wrong_version
            + self.wrong_kind
            + self.other_run
            + self.duplicate
            + self.stale
            + self.unauthenticated
    }

    pub fn add(&mut self, other: &RejectCounts) {
        self.undecodable += other.undecodable;
        self.wrong_version += other.wrong_version;
        self.wrong_kind += other.wrong_kind;
        self.other_run += other.other_run;
        self.duplicate += other.duplicate;
        self.stale += other.stale;
        self.unauthenticated += other.unauthenticated;
    }
}

/// Median, 99th percentile and maximum of a set of durations, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LatencySummary {
    pub count: u64,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl LatencySummary {
    /// Nearest-rank percentiles ([`crate::percentile`]) of `samples_us` (sorted in place).
    pub fn of(samples_us: &mut [f64]) -> Self {
        if samples_us.is_empty() {
            return Self::default();
        }
        samples_us.sort_by(f64::total_cmp);
        let rank = |p: f64| crate::percentile::nearest_rank(samples_us, p);
        let n = samples_us.len();
        Self { count: n as u64, median_us: rank(0.5), p99_us: rank(0.99), max_us: samples_us[n - 1] }
    }
}

/// A node's report, served on `explore/<trial>/<robot>/stats/<node>` (final once the trial ended).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NodeReport {
    pub node: String,
    /// The last tick the node stepped (0 before any).
    pub last_tick: Tick,
    pub ticks_stepped: u64,
    /// Wall time in the node's step function.
    pub step_total_ms: f64,
    pub step_max_ms: f64,
    /// Explorer: plans computed.
    pub plans: u64,
    /// Explorer: times the robot got stuck on its path and it planned around.
    pub stuck_events: u64,
    /// Drive: moves its footprint blocked.
    pub blocked_moves: u64,
    /// SLAM node: the localization's counters.
    pub localization: Option<LocalizationStats>,
    pub rejected: RejectCounts,
    /// From the send time of the input that completed a tick to the start of that tick's step.
    pub input_latency: LatencySummary,
    /// Resident memory now and at its peak (`VmRSS`, `VmHWM` of /proc/self/status), KiB.
    pub vm_rss_kib: u64,
    pub vm_hwm_kib: u64,
    /// The Zenoh peers the node's session is linked to directly when it reports (Zenoh's
    /// `peers_zid`; a router is not counted): the other three nodes in a launcher's own
    /// deployment, whose nodes link to each other, 0 for a node in client mode.
    pub peer_links: u32,
}

/// The map owner's full grid, served on `explore/<trial>/<robot>/map` for late joiners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSnapshot {
    /// The tick of the last map update applied (0 with `updates_applied == 0`: the empty map).
    pub tick: Tick,
    pub updates_applied: u64,
    pub geometry: GridGeometry,
    /// Row-major, `geometry.width · geometry.height` cells, row 0 at the bottom.
    pub counts: Vec<CellCounts>,
}

impl MapSnapshot {
    pub fn of(grid: &ReflectionGrid, tick: Tick, updates_applied: u64) -> Self {
        Self { tick, updates_applied, geometry: *grid.geometry(), counts: grid.counts().to_vec() }
    }

    /// The snapshot as a grid; `None` if the counts do not fill the geometry.
    pub fn to_grid(&self) -> Option<ReflectionGrid> {
        if self.counts.len() != self.geometry.len() {
            return None;
        }
        let mut grid = ReflectionGrid::new(self.geometry);
        for (i, c) in self.counts.iter().enumerate() {
            if !c.is_unknown() {
                grid.set(i, *c);
            }
        }
        Some(grid)
    }
}

/// `explore/<trial>/<robot>/status/json`: the status for people and tools.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusJson {
    pub trial: String,
    pub robot: String,
    pub run_id: u64,
    pub pose_in_map: Pose2,
    pub goal_in_map: Option<WorldPoint>,
    pub status: TrialStatus,
}
