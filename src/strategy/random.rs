//! [`RandomFrontier`]: the Random Frontier baseline of Holz et al. 2010, sec. 3.2, the next goal drawn
//! uniformly from the current frontier cells.

use super::{ExplorationView, GoalChoice, Strategy, StrategyKind};
use crate::message::GoalReason;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The Random Frontier baseline (Holz et al. 2010, sec. 3.2): the next goal is drawn uniformly
/// from the current frontier cells, from the trial's seeded generator.
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomFrontier;

impl Strategy for RandomFrontier {
    fn kind(&self) -> StrategyKind {
        StrategyKind::Random
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        if view.frontiers.is_empty() {
            return None;
        }
        let i = rng.random_range(0..view.frontiers.len());
        Some(GoalChoice::frontier(view.frontiers[i], reason))
    }
}
