//! The decision-theoretic reference strategy of González-Baños and Latombe (2002) as Holz et al.
//! (2010, sec. 3.2) apply it. (Implementation in progress in this session.)

use super::{ExplorationView, GoalChoice, Strategy, StrategyKind, closest_of};
use crate::message::GoalReason;
use crate::nodes::LaserConfig;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Candidate poses drawn per decision: n = 500 (Holz et al. 2010, sec. 3.3: "n > 500 samples did
/// not show considerable improvements").
pub const DT_SAMPLES_DEFAULT: usize = 500;
/// λ in u(p) = I(p)·exp(−λ·L(p)), per metre of path: 0.2 as suggested by González-Baños and
/// Latombe (2002) and used by Holz et al. (2010, sec. 3.2).
pub const DT_LAMBDA_DEFAULT: f64 = 0.2;
/// Candidates are drawn within this distance of a frontier cell ("in the vicinity of frontiers").
pub const DT_SAMPLE_RADIUS_DEFAULT_M: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecisionTheoreticParams {
    pub samples: usize,
    pub lambda_per_m: f64,
    pub sample_radius_m: f64,
    /// The laser the simulated scans use (the robot's own).
    pub sensor: LaserConfig,
}

impl Default for DecisionTheoreticParams {
    fn default() -> Self {
        Self {
            samples: DT_SAMPLES_DEFAULT,
            lambda_per_m: DT_LAMBDA_DEFAULT,
            sample_radius_m: DT_SAMPLE_RADIUS_DEFAULT_M,
            sensor: LaserConfig::default(),
        }
    }
}

pub struct DecisionTheoretic {
    params: DecisionTheoreticParams,
}

impl DecisionTheoretic {
    pub fn new(params: DecisionTheoreticParams) -> Self {
        Self { params }
    }
}

impl Strategy for DecisionTheoretic {
    fn kind(&self) -> StrategyKind {
        StrategyKind::DecisionTheoretic
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        _rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        let _ = self.params;
        closest_of(view, view.frontiers.iter().copied()).map(|flat| GoalChoice { flat, reason })
    }
}
