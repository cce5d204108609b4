use crate::config::TrialConfig;
use crate::evaluation::TrajectoryRow;
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::{Goal, Termination};
use serde::Serialize;

/// Wall time spent in one node's step over a trial (runtime bookkeeping, never fed back).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct NodeTiming {
    pub total_ms: f64,
    pub mean_per_tick_ms: f64,
    pub max_ms: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialSummary {
    pub world: String,
    pub strategy: String,
    pub seed: u64,
    pub start: Pose2,
    pub path_length_m: f64,
    pub coverage: f64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub ticks: u64,
    pub goals: u32,
    pub plans: u64,
    pub termination: Termination,
    pub trajectory_sha256: String,
    pub blocked_moves: u64,
    pub timing_ms: std::collections::BTreeMap<String, NodeTiming>,
    pub config: TrialConfig,
}

/// Everything a trial produced.
pub struct TrialResult {
    pub summary: TrialSummary,
    pub trajectory: Vec<TrajectoryRow>,
    pub goals: Vec<Goal>,
    pub final_map: ReflectionGrid,
}
