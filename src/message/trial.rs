//! [`TrialStatus`]: the trial's progress, published once per tick, with its [`TrialState`] and, once it has
//! ended, its [`Termination`] (`no_frontier` being the paper's criterion, Holz et al. 2010, sec. 3.1).

use super::Tick;
use serde::{Deserialize, Serialize};

/// Why a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// No reachable frontier was left (the paper's termination criterion).
    NoFrontier,
    /// The configured cap on simulated time was reached first.
    TimeCap,
    /// The robot made no progress through a bounded number of recovery attempts (it is wedged
    /// where its map says free, or its map no longer matches the world).
    Stuck,
    /// The trial could not run to an end (a node or the transport failed); the detail says why.
    Error,
}

impl Termination {
    pub const ALL: [Termination; 4] =
        [Termination::NoFrontier, Termination::TimeCap, Termination::Stuck, Termination::Error];

    pub fn as_str(self) -> &'static str {
        match self {
            Termination::NoFrontier => "no_frontier",
            Termination::TimeCap => "time_cap",
            Termination::Stuck => "stuck",
            Termination::Error => "error",
        }
    }
}

/// By name (`error` < `no_frontier` < `stuck` < `time_cap`), the order in which reports list
/// terminations.
impl Ord for Termination {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.as_str().cmp(other.as_str())
    }
}

impl PartialOrd for Termination {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialState {
    Running,
    Finished(Termination),
}

/// The trial's progress, published by the runtime once per tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialStatus {
    pub tick: Tick,
    pub sim_time_s: f64,
    pub path_length_m: f64,
    pub goals: u32,
    /// Coverage at the last sample (every [`crate::runtime::COVERAGE_SAMPLE_PERIOD_S`] of sim time).
    pub coverage: f64,
    /// Ticks so far whose scan registration failed and fell back to odometry.
    pub registration_failures: u64,
    pub state: TrialState,
}
