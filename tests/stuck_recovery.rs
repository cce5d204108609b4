//! A robot that makes no progress on its path for `STUCK_TIME_S` (wedged against something its map
//! shows thinner or elsewhere than it is) gets the path ahead of it marked impassable, and a
//! replanned path that goes around; one that moves is left alone.

use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{CellCounts, GridGeometry};
use explore::message::{CellUpdate, GoalReason, MapUpdate, PoseEstimate};
use explore::nodes::{BUMPED_AHEAD_M, ExplorerConfig, ExplorerNode, ExplorerOutput, STUCK_TIME_S};

const W: u32 = 80;
const H: u32 = 41;
const RES_M: f64 = 0.05;

fn explorer() -> ExplorerNode {
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), RES_M, W, H);
    ExplorerNode::new(ExplorerConfig::default(), 0.1, geometry, 1)
}

fn step(e: &mut ExplorerNode, tick: u64, x_m: f64, cells: Vec<CellUpdate>) -> ExplorerOutput {
    let estimate =
        PoseEstimate { tick, pose_in_map: Pose2::new(x_m, 20.5 * RES_M, 0.0), registration_failures: 0 };
    e.step(&estimate, &MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells })
}

/// Known free: columns 0..60 of a 2 m wide room, unknown beyond; the closest frontier is
/// straight ahead (+x) of a robot at cell (10, 20).
fn known() -> Vec<CellUpdate> {
    (0..H)
        .flat_map(|y| {
            (0..60)
                .map(move |x| CellUpdate { flat_index: y * W + x, counts: CellCounts { hits: 0, misses: 4 } })
        })
        .collect()
}

#[test]
fn a_robot_stuck_on_its_path_replans_around_the_spot_ahead() {
    let mut e = explorer();
    let x0 = 10.5 * RES_M;
    let first = step(&mut e, 0, x0, known());
    let path0 = first.path.expect("a path at tick 0");
    let stuck_ticks = (STUCK_TIME_S / 0.1).round() as u64;
    let mut replan = None;
    for tick in 1..=stuck_ticks + 1 {
        let out = step(&mut e, tick, x0, Vec::new());
        if let Some(goal) = out.goal {
            replan = Some((tick, goal, out.path.expect("a path with the goal")));
            break;
        }
    }
    let (tick, goal, path) = replan.expect("the stuck robot replanned");
    assert_eq!(tick, stuck_ticks, "replanned exactly after {STUCK_TIME_S} s without progress");
    assert_eq!(goal.reason, GoalReason::Replan);
    assert_eq!(e.stuck_events(), 1);
    // The first path ran straight ahead; the new one keeps clear of the spot it was stuck at.
    let spot = WorldPoint::new(x0 + BUMPED_AHEAD_M, 20.5 * RES_M);
    assert!(path0.waypoints_in_map.iter().any(|w| w.distance_m(spot) < 0.05));
    assert!(
        path.waypoints_in_map.iter().all(|w| w.distance_m(spot) > 0.1),
        "the replan went through the spot"
    );
}

#[test]
fn a_robot_that_moves_is_not_stuck() {
    let mut e = explorer();
    let x0 = 10.5 * RES_M;
    step(&mut e, 0, x0, known());
    for tick in 1..200u64 {
        // 3 cm per second: slow, but progress.
        let out = step(&mut e, tick, x0 + 0.003 * tick as f64, Vec::new());
        assert!(out.goal.is_none(), "tick {tick}: replanned a robot that moves");
    }
    assert_eq!(e.stuck_events(), 0);
}
