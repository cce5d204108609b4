//! [`Decision`]: one goal decision of the explorer as data, with what the strategy weighed.

use super::{GoalReason, Tick};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::CellIndex;
use serde::{Deserialize, Serialize};

/// At most this many candidates are kept in a [`Decision`], the best first: enough to see what
/// the runner-up lost by, small enough to publish at every decision (a frontier of a large map
/// has thousands of cells; their number is in `frontier_cells`).
pub const DECISION_CANDIDATES_MAX: usize = 10;

/// A candidate goal and its score terms. A strategy fills the terms it uses; the others are none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecisionCandidate {
    pub cell: CellIndex,
    /// The cell's centre (for `dt`: the candidate pose's position).
    pub point_in_map: WorldPoint,
    /// Length of the planned path from the robot (Dijkstra cost; for `dt` the path to the
    /// candidate's frontier plus the step to the pose: its `L`), metres.
    pub path_cost_m: f64,
    /// `closest-rr-seg`: whether the cell lies in the robot's map segment.
    pub in_robot_segment: Option<bool>,
    /// `dt`: the expected information gain `I` of a scan from the pose, nats.
    pub gain_nats: Option<f64>,
    /// `dt`: the utility `u = I · exp(−λ · L)`.
    pub utility: Option<f64>,
}

/// The decision-theoretic strategy's figures of one decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DtDecisionTerms {
    /// λ of `u = I · exp(−λ · L)`, per metre.
    pub lambda_per_m: f64,
    /// Candidate poses drawn, and the sampling attempts it took.
    pub candidates: u32,
    pub attempts: u32,
    /// Candidates whose scan was simulated (the others could not win by their gain's bound).
    pub scored: u32,
    /// Whether the strategy fell back to the closest frontier (no candidate with a gain).
    pub fell_back_to_closest: bool,
}

/// One goal decision of the explorer: published on `explore/<trial>/<robot>/decision` whenever
/// the explorer plans (Holz et al. 2010, Fig. 3, step 5), including the last plan, which finds no
/// frontier and ends the trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub tick: Tick,
    /// Why a goal was needed: `new_goal`, `recheck` or `replan`.
    pub trigger: GoalReason,
    /// Why this goal (`segment_preference` when the robot's segment won over the closest frontier);
    /// none when no goal was chosen.
    pub choice: Option<GoalReason>,
    pub robot_in_map: Pose2,
    /// Reachable frontier cells the strategy chose among (after the unobservable ones were taken out).
    pub frontier_cells: u32,
    /// Cells marked unobservable so far (goals that stayed frontiers though the robot reached them
    /// or gave up on them, with their neighbourhood).
    pub unobservable_cells: u32,
    /// The chosen goal; none when no frontier is left.
    pub chosen: Option<DecisionCandidate>,
    /// The best candidates by the strategy's own order, at most [`DECISION_CANDIDATES_MAX`]:
    /// closest, closest-rr and random by path cost (random draws uniformly, whatever the cost);
    /// closest-rr-seg those in the robot's segment first; dt by utility.
    pub candidates: Vec<DecisionCandidate>,
    pub dt: Option<DtDecisionTerms>,
}
