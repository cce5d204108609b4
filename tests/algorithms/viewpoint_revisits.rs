//! A frontier that viewpoint goals (the decision-theoretic strategy's poses near a frontier,
//! facing it) never observe (here: its unknown cells never come in, as behind glass) is given up
//! after a bounded number of them (`VIEWPOINT_ATTEMPTS_MAX`), and the explorer ends
//! `no_frontier` instead of sending the robot from viewpoint to viewpoint until the time cap.

use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{CellCounts, GridGeometry};
use explore::message::GoalReason;
use explore::message::{CellUpdate, ExplorerState, MapUpdate, PoseEstimate};
use explore::nodes::{ExplorerConfig, ExplorerNode, VIEWPOINT_ATTEMPTS_MAX};
use explore::strategy::{ExplorationView, GoalChoice, Strategy, StrategyKind};

/// Viewpoints of the lowest frontier cell, 10 and 14 cells to its left in turn, as the
/// hospital's dt trial alternated between two viewpoints 0.7 m apart.
struct AlternatingViewpoints {
    goals: u32,
}

impl Strategy for AlternatingViewpoints {
    fn kind(&self) -> StrategyKind {
        StrategyKind::DecisionTheoretic
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        _rng: &mut rand_chacha::ChaCha8Rng,
    ) -> Option<GoalChoice> {
        let &frontier = view.frontiers.first()?;
        self.goals += 1;
        let back = if self.goals.is_multiple_of(2) { 10 } else { 14 };
        Some(GoalChoice { flat: frontier - back, reason, observes: frontier })
    }
}

const W: u32 = 80;
const H: u32 = 60;
const CELL_M: f64 = 0.05;

fn cell(x: u32, y: u32, counts: CellCounts) -> CellUpdate {
    CellUpdate { flat_index: y * W + x, counts }
}

/// A 4 m × 3 m room walled all round but for a gap of 16 cells in its right wall, beyond which
/// nothing is ever observed.
fn room() -> Vec<CellUpdate> {
    let (free, wall) = (CellCounts { hits: 0, misses: 4 }, CellCounts { hits: 4, misses: 0 });
    let mut cells = Vec::new();
    for y in 0..H {
        for x in 0..W - 1 {
            let border = x == 0 || y == 0 || y == H - 1 || x == W - 2;
            let gap = x == W - 2 && (22..=37).contains(&y);
            if !border {
                cells.push(cell(x, y, free));
            } else if !gap {
                cells.push(cell(x, y, wall));
            }
        }
    }
    cells
}

/// Goals the explorer chooses, the robot put on each as soon as it is chosen, until the
/// explorer stops or `max_goals` were chosen; and the state it ends in.
fn viewpoint_goals(max_goals: usize) -> (usize, ExplorerState) {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), CELL_M, W, H);
    let mut explorer = ExplorerNode::new(ExplorerConfig::default(), 0.1, geometry, 7)
        .with_strategy(Box::new(AlternatingViewpoints { goals: 0 }));
    let mut pose = Pose2::new(1.0, 1.5, 0.0);
    let mut goals = 0;
    let mut update = room();
    for tick in 0..10 * max_goals as u64 {
        let estimate = PoseEstimate { tick, pose_in_map: pose, registration_failures: 0 };
        let cells = std::mem::take(&mut update);
        let out =
            explorer.step(&estimate, &MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells });
        if out.status.state != ExplorerState::Exploring {
            return (goals, out.status.state);
        }
        if let Some(goal) = out.goal {
            goals += 1;
            if goals > max_goals {
                break;
            }
            let c = goal.goal_cell;
            pose =
                Pose2::new((f64::from(c.x) + 0.5) * CELL_M, (f64::from(c.y) + 0.5) * CELL_M, pose.theta_rad);
        }
    }
    (goals, ExplorerState::Exploring)
}

#[test]
fn an_unobservable_frontier_is_given_up_after_bounded_viewpoint_goals() {
    // Six traversable frontier cells at the gap, each given up after at most
    // `VIEWPOINT_ATTEMPTS_MAX` viewpoints (fewer when one mark's disc covers its neighbours).
    let bound = 6 * usize::from(VIEWPOINT_ATTEMPTS_MAX);
    let (goals, state) = viewpoint_goals(50);
    assert_eq!(state, ExplorerState::NoFrontier, "after {goals} goals");
    assert!(goals <= bound, "{goals} goals, at most {bound} expected");
}
