//! A robot that makes no progress on its path for `STUCK_TIME_S` (wedged against something its map
//! shows thinner or elsewhere than it is) gets the path ahead of it marked impassable, and a
//! replanned path that goes around; one that moves is left alone.

use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{CellCounts, GridGeometry};
use explore::message::{CellUpdate, ExplorerState, GoalReason, MapUpdate, PoseEstimate};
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

/// A corridor too narrow to be traversable (0.25 m from its centre line to either wall, under
/// d_max = 0.30 m, but wider than the 0.20 m footprint) between walls from x = 15 to x = 65 cells;
/// known free space goes on to x = 5 and x = 75, open to unknown space, so that the frontiers lie
/// at both ends. A closed room above the corridor has its doorway next to the robot: the robot's
/// escape region meets traversable space first in the room, which has no frontier.
fn corridor_with_a_closed_room() -> Vec<CellUpdate> {
    let free = CellCounts { hits: 0, misses: 4 };
    let wall = CellCounts { hits: 4, misses: 0 };
    let mut cells = Vec::new();
    for y in 0..H {
        for x in 0..W {
            let in_corridor = (5..=75).contains(&x) && (11..=19).contains(&y);
            let corridor_wall = (15..=65).contains(&x) && (y == 10 || y == 20);
            let doorway = y == 20 && (38..=46).contains(&x);
            let in_room = (31..=51).contains(&x) && (21..=39).contains(&y);
            let room_wall = (30..=52).contains(&x) && (20..=40).contains(&y) && !in_room;
            let counts = if in_corridor || doorway || in_room {
                free
            } else if corridor_wall || room_wall {
                wall
            } else {
                continue;
            };
            cells.push(CellUpdate { flat_index: y * W + x, counts });
        }
    }
    cells
}

#[test]
fn a_robot_boxed_in_by_its_own_bump_marks_leaves_the_other_way() {
    let mut e = explorer();
    let (x0, y0) = (50.5 * RES_M, 15.5 * RES_M);
    let at =
        |tick: u64| PoseEstimate { tick, pose_in_map: Pose2::new(x0, y0, 0.0), registration_failures: 0 };
    let empty = |tick: u64| MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells: Vec::new() };
    let first = e.step(
        &at(0),
        &MapUpdate {
            tick: 0,
            rebase: Vec::new(),
            insertions: Vec::new(),
            cells: corridor_with_a_closed_room(),
        },
    );
    let goal0 = first.goal.expect("a goal at tick 0");
    assert!(goal0.goal_in_map.x_m > x0, "the closest frontier is the corridor's east end: {goal0:?}");
    let mut replan = None;
    for tick in 1..=(STUCK_TIME_S / 0.1).round() as u64 + 1 {
        let out = e.step(&at(tick), &empty(tick));
        if let Some(goal) = out.goal {
            replan = Some((goal, out.path.expect("a path with the goal")));
            break;
        }
    }
    let (goal, path) = replan.expect("the stuck robot replanned");
    assert_eq!(e.stuck_events(), 1);
    // The way east is what it bumped into; the way west is open. Forgetting the bump marks
    // because the first escape region led only into the closed room would send it east again.
    assert!(goal.goal_in_map.x_m < x0, "replanned east again, into the spot it is stuck at: {goal:?}");
    let spot = WorldPoint::new(x0 + BUMPED_AHEAD_M, y0);
    assert!(
        path.waypoints_in_map.iter().all(|w| w.distance_m(spot) > 0.1),
        "the replan went through the spot"
    );
}

#[test]
fn a_goal_closer_than_the_bump_mark_is_given_up_when_the_robot_cannot_reach_it() {
    // Known free space up to column 14, unknown beyond: the closest frontier is 0.175 m ahead of
    // the robot, outside the goal tolerance (0.15 m) and closer than the bump mark's distance.
    let free = CellCounts { hits: 0, misses: 4 };
    let cells = (0..H)
        .flat_map(|y| (0..=14).map(move |x| CellUpdate { flat_index: y * W + x, counts: free }))
        .collect();
    let mut e = explorer();
    let x0 = 10.5 * RES_M;
    let first = step(&mut e, 0, x0, cells).goal.expect("a goal at tick 0");
    assert!(first.goal_in_map.distance_m(WorldPoint::new(x0, 20.5 * RES_M)) < BUMPED_AHEAD_M);
    let mut goals = Vec::new();
    for tick in 1..=(3.0 * STUCK_TIME_S / 0.1).round() as u64 {
        if let Some(goal) = step(&mut e, tick, x0, Vec::new()).goal {
            goals.push(goal);
        }
    }
    // A robot that cannot get there is wedged against whatever hides the goal's unknown
    // neighbours: every replan picks another frontier, never the one it is stuck before.
    assert!(!goals.is_empty(), "the stuck robot never replanned");
    for goal in &goals {
        assert!(
            goal.goal_in_map.distance_m(first.goal_in_map) > 0.25,
            "replanned to the goal it cannot reach: {goal:?} after {first:?}"
        );
    }
}

#[test]
fn the_escape_region_keeps_out_of_gaps_the_footprint_may_not_fit() {
    // A corridor between walls at y = 10 and y = 20 (0.25 m from the centre line to either wall:
    // the 0.20 m footprint fits with a cell's margin) from x = 30 to x = 70, narrowed by walls at
    // y = 11 and y = 19 for x = 30..40 (0.20 m: touching, at the map's resolution). Known free
    // space goes on to x = 5 and x = 75, open to unknown space. The robot stands in the wide part
    // at x = 44, nearer the west end, through the narrow part.
    let free = CellCounts { hits: 0, misses: 4 };
    let wall = CellCounts { hits: 4, misses: 0 };
    let mut cells = Vec::new();
    for y in 10..=20u32 {
        for x in 5..=75u32 {
            let outer = (30..=70).contains(&x) && (y == 10 || y == 20);
            let inner = (30..=40).contains(&x) && (y == 11 || y == 19);
            let counts = if outer || inner { wall } else { free };
            cells.push(CellUpdate { flat_index: y * W + x, counts });
        }
    }
    // Open space above and below the corridor's ends, so that the ends are traversable.
    for y in (0..10u32).chain(21..H) {
        for x in (5..30u32).chain(71..=75) {
            cells.push(CellUpdate { flat_index: y * W + x, counts: free });
        }
    }
    let mut e = explorer();
    let (x0, y0) = (44.5 * RES_M, 15.5 * RES_M);
    let estimate = PoseEstimate { tick: 0, pose_in_map: Pose2::new(x0, y0, 0.0), registration_failures: 0 };
    let out = e.step(&estimate, &MapUpdate { tick: 0, rebase: Vec::new(), insertions: Vec::new(), cells });
    let path = out.path.expect("a path at tick 0");
    let narrow =
        |w: &WorldPoint| (30.0 * RES_M..=41.0 * RES_M).contains(&w.x_m) && (0.5..0.95).contains(&w.y_m);
    assert!(
        !path.waypoints_in_map.iter().any(narrow),
        "the path squeezes through the 0.20 m gap: {:?}",
        out.goal
    );
}

#[test]
fn bump_marks_that_outlive_the_stuck_series_do_not_end_the_exploration() {
    // A corridor between walls at y = 13 and y = 27 (traversable rows 19..=21; the footprint
    // surely fits in rows 18..=22, which a bump mark closes), known free from x = 5 to x = 60 and
    // open to unknown space at both ends.
    let free = CellCounts { hits: 0, misses: 4 };
    let wall = CellCounts { hits: 4, misses: 0 };
    let mut cells = Vec::new();
    for y in 13..=27u32 {
        for x in 5..=60u32 {
            let counts = if y == 13 || y == 27 { wall } else { free };
            cells.push(CellUpdate { flat_index: y * W + x, counts });
        }
    }
    let mut e = explorer();
    let y0 = 20.5 * RES_M;
    let at = |tick: u64, x_m: f64| PoseEstimate {
        tick,
        pose_in_map: Pose2::new(x_m, y0, 0.0),
        registration_failures: 0,
    };
    let empty = |tick: u64| MapUpdate { tick, rebase: Vec::new(), insertions: Vec::new(), cells: Vec::new() };
    let x0 = 40.5 * RES_M;
    let first = e.step(&at(0, x0), &MapUpdate { tick: 0, rebase: Vec::new(), insertions: Vec::new(), cells });
    assert!(first.goal.expect("a goal at tick 0").goal_in_map.x_m > x0, "the east end is closer");
    // Stuck: the bump mark ahead closes the corridor, so the replan goes west.
    let mut tick = 0;
    let west = loop {
        tick += 1;
        assert!(tick < 100, "the stuck robot never replanned");
        if let Some(goal) = e.step(&at(tick, x0), &empty(tick)).goal {
            break goal;
        }
    };
    assert!(west.goal_in_map.x_m < x0, "replanned east through the bump mark: {west:?}");
    // The robot reaches the west end (that ends the stuck series); nothing is left there, and
    // the east end is behind its bump marks, which stay for a minute.
    tick += 1;
    let out = e.step(&at(tick, west.goal_in_map.x_m), &empty(tick));
    assert_eq!(out.status.state, ExplorerState::Exploring, "ended the exploration with the east end unseen");
    let east = out.goal.expect("a new goal once the west end was reached");
    assert!(east.goal_in_map.x_m > x0, "the new goal is the corridor's east end: {east:?}");
}

#[test]
fn a_frontier_only_beyond_a_passage_the_robot_keeps_bumping_in_is_given_up_as_no_frontier() {
    // A corridor between walls at y = 15 and y = 25 (0.25 m from the centre line to either wall:
    // under d_max, so not traversable, but the footprint fits), closed at its west end (x = 15),
    // opening at x = 50 into a free area that ends at unknown space at x = 60. The robot stands in
    // the corridor and never moves (the passage is narrower in the world than in its map). Half
    // the stuck attempts spent, the frontiers beyond are given up: `no_frontier`, where forgetting
    // the bump marks each time sent the robot back into the same spot until the last attempt
    // ended the trial `stuck`.
    let free = CellCounts { hits: 0, misses: 4 };
    let wall = CellCounts { hits: 4, misses: 0 };
    let mut cells = Vec::new();
    for y in 0..H {
        for x in 15..=60u32 {
            let corridor = x < 50;
            if corridor && !(15..=25).contains(&y) {
                continue;
            }
            let is_wall = corridor && (y == 15 || y == 25 || x == 15);
            cells.push(CellUpdate { flat_index: y * W + x, counts: if is_wall { wall } else { free } });
        }
    }
    let mut e = explorer();
    let x0 = 40.5 * RES_M;
    let first = step(&mut e, 0, x0, cells).goal.expect("a goal at tick 0");
    assert!(first.goal_in_map.x_m > 50.0 * RES_M, "the frontiers lie beyond the corridor: {first:?}");
    let attempts = ExplorerConfig::default().max_stuck_attempts;
    let ticks = (f64::from(attempts + 2) * STUCK_TIME_S / 0.1).round() as u64;
    let mut end = None;
    for tick in 1..=ticks {
        let state = step(&mut e, tick, x0, Vec::new()).status.state;
        if state != ExplorerState::Exploring {
            end = Some((tick, state));
            break;
        }
    }
    let (tick, state) = end.expect("the exploration never ended");
    assert_eq!(
        state,
        ExplorerState::NoFrontier,
        "ended at tick {tick} after {} stuck events",
        e.stuck_events()
    );
    assert_eq!(u64::from(attempts.div_ceil(2)), e.stuck_events(), "given up after half the attempts");
}
