//! Exploration strategies: how the explorer picks the next best view among the frontier cells,
//! and whether it keeps an active goal. The explorer node computes traversability, reachability
//! and frontiers (Holz et al. 2010, Fig. 3 steps 1–4); a strategy does step 5.

mod closest;
mod decision_theoretic;
mod information_gain;
mod random;
mod segmented;

pub use closest::{ClosestFrontier, closest_of};
pub use decision_theoretic::{
    DT_ATTEMPTS_PER_SAMPLE, DT_LAMBDA_DEFAULT, DT_MIN_CANDIDATE_DISTANCE_M, DT_SAMPLE_RADIUS_DEFAULT_M,
    DT_SAMPLES_DEFAULT, DecisionTheoretic, DecisionTheoreticParams, DtCandidateScore, DtDecision,
};
pub use information_gain::{
    GainScratch, ScanGain, ScanSimulator, binary_entropy_nats, cell_entropy_nats, expected_information_gain,
    map_entropy_nats, simulate_scan_gain,
};
pub use random::RandomFrontier;
pub use segmented::{SegmentedClosestFrontier, segment_known_space};

use crate::geometry::Pose2;
use crate::grid::{ReachabilityMap, ReflectionGrid, TraversabilityMap};
use crate::message::{DECISION_CANDIDATES_MAX, Decision, DecisionCandidate, GoalReason};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// What a strategy sees when it chooses a goal.
pub struct ExplorationView<'a> {
    pub grid: &'a ReflectionGrid,
    pub traversability: &'a TraversabilityMap,
    /// Path costs from the robot: to every reachable cell, or as far as
    /// [`Strategy::reach_needed`] asked for.
    pub reachability: &'a ReachabilityMap,
    /// Reachable, traversable cells with an unknown neighbour, ascending flat index; never empty
    /// (all of them, whatever [`Strategy::reach_needed`] says).
    pub frontiers: &'a [u32],
    pub robot_flat: usize,
    pub pose_in_map: Pose2,
}

/// Frontier cell `flat` as a decision candidate with its path cost (no other terms).
pub fn decision_candidate(view: &ExplorationView<'_>, flat: u32) -> DecisionCandidate {
    let g = view.grid.geometry();
    let cell = g.cell_at(flat as usize);
    DecisionCandidate {
        cell,
        point_in_map: g.center_of(cell),
        path_cost_m: f64::from(view.reachability.cost_cells(flat as usize)) * g.resolution_m,
        in_robot_segment: None,
        gain_nats: None,
        utility: None,
    }
}

/// The `k` reachable cells of `candidates` with the shortest paths, in the order of
/// [`closest_of`] (path cost, ties to the lowest flat index): the first is its choice.
pub fn closest_candidates(
    view: &ExplorationView<'_>,
    candidates: impl Iterator<Item = u32>,
    k: usize,
) -> Vec<DecisionCandidate> {
    let mut costed: Vec<(f32, u32)> = candidates
        .map(|flat| (view.reachability.cost_cells(flat as usize), flat))
        .filter(|(cost, _)| cost.is_finite())
        .collect();
    let order = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if costed.len() > k && k > 0 {
        costed.select_nth_unstable_by(k - 1, order);
    }
    costed.truncate(k);
    costed.sort_unstable_by(order);
    costed.into_iter().map(|(_, flat)| decision_candidate(view, flat)).collect()
}

/// How much of the reachability map a strategy reads ([`Strategy::reach_needed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReachNeeded {
    /// Path costs to every reachable cell.
    All,
    /// Path costs to the `n` frontier cells closest by path cost (ties to the lowest flat index)
    /// and to every cell at most as far: the other frontier cells read as unreached, though they
    /// are still in [`ExplorationView::frontiers`].
    ClosestFrontiers(usize),
}

/// A chosen goal cell and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GoalChoice {
    pub flat: u32,
    pub reason: GoalReason,
    /// The frontier cell the goal is to observe: the goal itself for the frontier strategies,
    /// the frontier a decision-theoretic viewpoint faces.
    pub observes: u32,
}

impl GoalChoice {
    /// A frontier cell as the goal.
    pub fn frontier(flat: u32, reason: GoalReason) -> Self {
        Self { flat, reason, observes: flat }
    }
}

/// One exploration strategy. Implementations must be deterministic given the generator.
pub trait Strategy: Send {
    fn kind(&self) -> StrategyKind;

    /// Chooses the next goal among `view.frontiers`. `reason` is why a goal is needed now.
    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice>;

    /// Describes the decision [`Self::select_goal`] just made on the same view: fills
    /// `decision.candidates` (at most [`DECISION_CANDIDATES_MAX`], the best first by the strategy's
    /// own order) with the score terms the strategy uses, and its own figures. Runs once per
    /// decision, never changes what the strategy will choose. The default lists the closest
    /// frontier cells by path cost.
    fn describe(&self, view: &ExplorationView<'_>, decision: &mut Decision) {
        decision.candidates =
            closest_candidates(view, view.frontiers.iter().copied(), DECISION_CANDIDATES_MAX);
    }

    /// How much of `view.reachability` [`Self::select_goal`] and [`Self::describe`] read: the
    /// explorer's search stops once it has settled that much (issue 16). The default, the whole
    /// map, is always right; a strategy that reads less may say so to plan faster.
    fn reach_needed(&self) -> ReachNeeded {
        ReachNeeded::All
    }

    /// Called on every tick while a goal is active; returning false abandons the goal and asks for
    /// a new one. Must be cheap (it runs per tick). The default keeps the goal until it is reached.
    fn keep_goal(&mut self, _grid: &ReflectionGrid, _goal_flat: usize) -> bool {
        true
    }
}

/// The strategies, by the names the CLI and config files take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StrategyKind {
    /// Random frontier: uniform over the frontier cells (Holz et al. 2010, sec. 3.2, baseline).
    #[serde(rename = "random")]
    Random,
    /// Closest frontier (Yamauchi 1997; Holz et al. 2010, Fig. 3).
    #[serde(rename = "closest")]
    Closest,
    /// Closest frontier with repetitive re-checking (sec. 2.3).
    #[serde(rename = "closest-rr")]
    ClosestRr,
    /// Closest frontier with re-checking, preferring frontiers in the robot's map segment (sec. 2.4).
    #[serde(rename = "closest-rr-seg")]
    ClosestRrSeg,
    /// The decision-theoretic strategy of González-Baños and Latombe (2002), as in sec. 3.2.
    #[serde(rename = "dt")]
    DecisionTheoretic,
}

impl StrategyKind {
    pub const ALL: &'static [StrategyKind] = &[
        StrategyKind::Random,
        StrategyKind::Closest,
        StrategyKind::ClosestRr,
        StrategyKind::ClosestRrSeg,
        StrategyKind::DecisionTheoretic,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            StrategyKind::Random => "random",
            StrategyKind::Closest => "closest",
            StrategyKind::ClosestRr => "closest-rr",
            StrategyKind::ClosestRrSeg => "closest-rr-seg",
            StrategyKind::DecisionTheoretic => "dt",
        }
    }

    /// Whether the strategy re-checks its goal on every tick (sec. 2.3).
    pub fn rechecks(self) -> bool {
        matches!(self, StrategyKind::ClosestRr | StrategyKind::ClosestRrSeg)
    }
}

/// A strategy and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategyConfig {
    pub kind: StrategyKind,
    pub dt: DecisionTheoreticParams,
    pub segmentation: crate::segmentation::SegmentationParams,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        Self {
            kind: StrategyKind::Closest,
            dt: DecisionTheoreticParams::default(),
            segmentation: crate::segmentation::SegmentationParams::default(),
        }
    }
}

impl StrategyConfig {
    pub fn build(&self) -> Box<dyn Strategy> {
        match self.kind {
            StrategyKind::Random => Box::new(RandomFrontier),
            StrategyKind::Closest => Box::new(ClosestFrontier { recheck: false }),
            StrategyKind::ClosestRr => Box::new(ClosestFrontier { recheck: true }),
            StrategyKind::ClosestRrSeg => Box::new(SegmentedClosestFrontier::new(self.segmentation)),
            StrategyKind::DecisionTheoretic => Box::new(DecisionTheoretic::new(self.dt)),
        }
    }
}

impl fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown strategy '{name}' (known: {known})")]
pub struct UnknownStrategy {
    pub name: String,
    pub known: String,
}

impl FromStr for StrategyKind {
    type Err = UnknownStrategy;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        StrategyKind::ALL.iter().copied().find(|k| k.as_str() == s).ok_or_else(|| UnknownStrategy {
            name: s.to_string(),
            known: StrategyKind::ALL.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", "),
        })
    }
}
