//! [`ClosestFrontier`]: the strategies `closest` and `closest-rr` (Holz et al. 2010, Fig. 3 step 5; with
//! repetitive re-checking, sec. 2.3), and [`closest_of`], the closest of a set of candidates by path cost.

use super::{ExplorationView, GoalChoice, ReachNeeded, Strategy, StrategyKind};
use crate::grid::ReflectionGrid;
use crate::message::{DECISION_CANDIDATES_MAX, GoalReason};
use rand_chacha::ChaCha8Rng;

/// The frontier cell with the shortest path from the robot (Holz et al. 2010, Fig. 3, eq. 3);
/// ties go to the lowest flat index. With `recheck`, repetitive re-checking (sec. 2.3): on every
/// tick the goal is kept only while it is still adjacent to a cell of unknown reflectivity, an
/// O(1) look-up.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClosestFrontier {
    pub recheck: bool,
}

/// The closest of `candidates` by path cost, ties to the lowest flat index.
pub fn closest_of(view: &ExplorationView<'_>, candidates: impl Iterator<Item = u32>) -> Option<u32> {
    let mut best: Option<(f32, u32)> = None;
    for flat in candidates {
        let cost = view.reachability.cost_cells(flat as usize);
        if !cost.is_finite() {
            continue;
        }
        match best {
            Some((c, f)) if c < cost || (c == cost && f < flat) => {}
            _ => best = Some((cost, flat)),
        }
    }
    best.map(|(_, flat)| flat)
}

impl Strategy for ClosestFrontier {
    fn kind(&self) -> StrategyKind {
        if self.recheck { StrategyKind::ClosestRr } else { StrategyKind::Closest }
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        _rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        closest_of(view, view.frontiers.iter().copied()).map(|flat| GoalChoice::frontier(flat, reason))
    }

    /// The choice is the closest frontier cell and the description lists the
    /// [`DECISION_CANDIDATES_MAX`] closest: nothing farther is read.
    fn reach_needed(&self) -> ReachNeeded {
        ReachNeeded::ClosestFrontiers(DECISION_CANDIDATES_MAX)
    }

    fn keep_goal(&mut self, grid: &ReflectionGrid, goal_flat: usize) -> bool {
        !self.recheck || grid.has_unknown_neighbour(goal_flat)
    }
}
