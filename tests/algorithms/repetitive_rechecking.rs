//! Repetitive re-checking (Holz et al. 2010, sec. 2.3): the goal is abandoned exactly on the tick
//! on which its last unknown neighbour is observed, and not before; plain closest-frontier keeps it.

use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{CellCounts, CellIndex, GridGeometry};
use explore::message::{CellUpdate, GoalReason, MapUpdate, PoseEstimate};
use explore::nodes::{ExplorerConfig, ExplorerNode, ExplorerOutput};
use explore::strategy::{StrategyConfig, StrategyKind};

const W: u32 = 40;
const H: u32 = 21;

fn free(x: i32, y: i32) -> CellUpdate {
    CellUpdate { flat_index: (y as u32) * W + x as u32, counts: CellCounts { hits: 0, misses: 4 } }
}

fn explorer(kind: StrategyKind) -> ExplorerNode {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, W, H);
    let config = ExplorerConfig {
        strategy: StrategyConfig { kind, ..StrategyConfig::default() },
        ..ExplorerConfig::default()
    };
    ExplorerNode::new(config, 0.1, geometry, 1)
}

fn step(e: &mut ExplorerNode, tick: u64, cells: Vec<CellUpdate>) -> ExplorerOutput {
    // The robot stands still at the centre of cell (5, 10).
    let estimate = PoseEstimate {
        tick,
        pose_in_map: Pose2::new(5.5 * 0.05, 10.5 * 0.05, 0.0),
        registration_failures: 0,
    };
    e.step(&estimate, &MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells })
}

fn run(kind: StrategyKind) -> Vec<ExplorerOutput> {
    let mut e = explorer(kind);
    // Known free: columns 0..20; unknown beyond. No obstacles, so every known cell is traversable
    // and the closest frontier from (5, 10) is (19, 10), whose unknown neighbours are column 20,
    // rows 9..=11.
    let known: Vec<CellUpdate> = (0..H as i32).flat_map(|y| (0..20).map(move |x| free(x, y))).collect();
    let out0 = step(&mut e, 0, known);
    let out1 = step(&mut e, 1, vec![free(20, 9), free(20, 10)]);
    let out2 = step(&mut e, 2, vec![free(20, 11)]);
    vec![out0, out1, out2]
}

#[test]
fn recheck_abandons_the_goal_on_the_tick_its_last_unknown_neighbour_is_observed() {
    let out = run(StrategyKind::ClosestRr);
    let first = out[0].goal.expect("a goal at tick 0");
    assert_eq!(first.goal_cell, CellIndex::new(19, 10));
    assert_eq!(first.reason, GoalReason::NewGoal);
    assert!(out[1].goal.is_none(), "still a frontier at tick 1: the goal must be kept");
    let second = out[2].goal.expect("the goal is abandoned at tick 2");
    assert_eq!(second.reason, GoalReason::Recheck);
    assert_ne!(second.goal_cell, first.goal_cell);
    assert_eq!(out[2].status.goal_revision, 2);
}

#[test]
fn plain_closest_keeps_a_goal_that_is_no_longer_a_frontier() {
    let out = run(StrategyKind::Closest);
    assert!(out[0].goal.is_some());
    assert!(out[1].goal.is_none() && out[2].goal.is_none());
    assert_eq!(out[2].status.goal_revision, 1);
}
