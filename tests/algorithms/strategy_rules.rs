//! The frontier strategies' rules on hand-built maps with hand-computed path costs (issue 15):
//! closest frontier's tie rule, random frontier's uniform draw, and the segmented strategy's
//! preference for the robot's own room.

use explore::geometry::{Pose2, WorldPoint};
use explore::grid::{
    CellCounts, GridGeometry, ReachabilityMap, ReflectionGrid, TraversabilityMap, TraversabilityParams,
    extract_frontiers,
};
use explore::message::GoalReason;
use explore::segmentation::SegmentationParams;
use explore::strategy::{
    ClosestFrontier, ExplorationView, RandomFrontier, SegmentedClosestFrontier, Strategy, closest_of,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const FREE: CellCounts = CellCounts { hits: 0, misses: 4 };
const WALL: CellCounts = CellCounts { hits: 4, misses: 0 };
const UNKNOWN: CellCounts = CellCounts { hits: 0, misses: 0 };

/// A map with its planning products, as the explorer computes them.
struct Planned {
    grid: ReflectionGrid,
    traversability: TraversabilityMap,
    reachability: ReachabilityMap,
    frontiers: Vec<u32>,
    robot_flat: usize,
}

impl Planned {
    fn new(width: u32, height: u32, robot: (u32, u32), cell: impl Fn(u32, u32) -> CellCounts) -> Self {
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, width, height);
        let mut grid = ReflectionGrid::new(geometry);
        for y in 0..height {
            for x in 0..width {
                grid.set((y * width + x) as usize, cell(x, y));
            }
        }
        let mut traversability = TraversabilityMap::default();
        traversability.compute(&grid, &TraversabilityParams::default());
        let robot_flat = (robot.1 * width + robot.0) as usize;
        assert!(traversability.is_traversable(robot_flat), "the robot's cell must be traversable");
        let mut reachability = ReachabilityMap::default();
        reachability.compute(width as usize, height as usize, traversability.traversable(), robot_flat);
        let mut frontiers = Vec::new();
        extract_frontiers(&grid, &traversability, &reachability, &mut frontiers);
        Self { grid, traversability, reachability, frontiers, robot_flat }
    }

    fn view(&self) -> ExplorationView<'_> {
        ExplorationView {
            grid: &self.grid,
            traversability: &self.traversability,
            reachability: &self.reachability,
            frontiers: &self.frontiers,
            robot_flat: self.robot_flat,
            pose_in_map: Pose2::default(),
        }
    }

    fn x_of(&self, flat: u32) -> u32 {
        flat % self.grid.geometry().width
    }
}

/// A 61 × 21-cell corridor (3.05 m × 1.05 m), walls along y = 0 and y = 20, unknown beyond
/// x = 2 and x = 58. With d_max = 0.3 m (6 cells) the rows 6..=14 are traversable, so the
/// frontier cells are x = 3 and x = 57 on those rows, 18 of them.
fn corridor(robot_x: u32) -> Planned {
    Planned::new(61, 21, (robot_x, 10), |x, y| {
        if y == 0 || y == 20 {
            WALL
        } else if x <= 2 || x >= 58 {
            UNKNOWN
        } else {
            FREE
        }
    })
}

#[test]
fn closest_frontier_breaks_a_tie_towards_the_lowest_flat_index() {
    let c = corridor(30);
    assert_eq!(c.frontiers.len(), 18);
    // By hand: straight along row 10, 27 cells either way; (3, 10) has flat index 10·61 + 3.
    let (left, right) = (10 * 61 + 3, 10 * 61 + 57);
    assert_eq!(c.reachability.cost_cells(left as usize), 27.0);
    assert_eq!(c.reachability.cost_cells(right as usize), 27.0);
    let view = c.view();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut closest = ClosestFrontier { recheck: false };
    let choice = closest.select_goal(&view, GoalReason::NewGoal, &mut rng).unwrap();
    assert_eq!((choice.flat, choice.reason), (left, GoalReason::NewGoal));
    // The rule, not the order the candidates come in.
    assert_eq!(closest_of(&view, c.frontiers.iter().rev().copied()), Some(left));
    // One cell to the right, the right end is nearer: 26 against 28.
    let c = corridor(31);
    assert_eq!(closest_of(&c.view(), c.frontiers.iter().copied()), Some(right));
    // Re-checking keeps a goal only while it still borders unknown space.
    let mut rr = ClosestFrontier { recheck: true };
    assert!(rr.keep_goal(&c.grid, left as usize));
    assert!(!rr.keep_goal(&c.grid, (10 * 61 + 30) as usize));
    assert!(closest.keep_goal(&c.grid, (10 * 61 + 30) as usize), "without re-checking a goal is kept");
}

#[test]
fn random_frontier_draws_every_frontier_cell_alike_and_repeats_with_its_seed() {
    let c = corridor(30);
    let view = c.view();
    let n = c.frontiers.len();
    let draws = 100 * n;
    let mut counts = vec![0usize; n];
    for seed in 0..draws as u64 {
        let pick = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            RandomFrontier.select_goal(&view, GoalReason::NewGoal, &mut rng).unwrap().flat
        };
        let flat = pick(seed);
        assert_eq!(flat, pick(seed), "the same seed draws the same frontier");
        let i = c.frontiers.iter().position(|&f| f == flat).expect("a frontier cell");
        counts[i] += 1;
    }
    // 100 expected per cell, binomial σ ≈ 9.7: within 4σ.
    for (i, &k) in counts.iter().enumerate() {
        assert!((61..=139).contains(&k), "frontier {i} drawn {k} times of {draws}: {counts:?}");
    }
}

/// Room A (x 1..=83, 4.15 m) and room B (x 88..=130) behind a 0.2 m wall with a 0.8 m door
/// (rows 26..=41). A is unknown for x ≤ 10, B for x ≥ 120. The robot stands in A at x = 75, so
/// B's frontier (x = 119, 44 cells along row 34 through the door) is nearer than A's (x = 11,
/// 64 cells): closest goes to B, the segmented strategy stays in A, the robot's room.
#[test]
fn the_segmented_strategy_prefers_the_frontier_in_the_robot_s_room() {
    let (w, h) = (132, 68);
    let c = Planned::new(w, h, (75, 34), |x, y| {
        let border = x == 0 || y == 0 || x == w - 1 || y == h - 1;
        let wall = (84..=87).contains(&x) && !(26..=41).contains(&y);
        if border || wall {
            WALL
        } else if x <= 10 || x >= 120 {
            UNKNOWN
        } else {
            FREE
        }
    });
    let view = c.view();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let near = closest_of(&view, c.frontiers.iter().copied()).unwrap();
    assert_eq!(c.x_of(near), 119);
    assert_eq!(c.reachability.cost_cells(near as usize), 44.0);
    let mut seg = SegmentedClosestFrontier::new(SegmentationParams::default());
    let choice = seg.select_goal(&view, GoalReason::NewGoal, &mut rng).unwrap();
    assert_eq!(c.x_of(choice.flat), 11, "chose x = {} instead of room A's frontier", c.x_of(choice.flat));
    assert_eq!(c.reachability.cost_cells(choice.flat as usize), 64.0);
}

/// A strategy of one's own runs in a trial in place of the configured one
/// (`run_trial_with_strategy`): the paper's closest frontier plugged in that way is the same
/// trial as configured, and a strategy that takes the frontier cell with the highest flat index
/// gets exactly that cell as every goal.
#[test]
fn a_strategy_of_one_s_own_drives_the_trial() {
    use explore::runtime::{TickMessages, run_trial, run_trial_with_strategy};
    use explore::strategy::{ClosestFrontier, GoalChoice, Strategy, StrategyKind};
    struct HighestIndex;
    impl Strategy for HighestIndex {
        fn kind(&self) -> StrategyKind {
            StrategyKind::Closest
        }
        fn select_goal(
            &mut self,
            view: &ExplorationView<'_>,
            reason: GoalReason,
            _rng: &mut rand_chacha::ChaCha8Rng,
        ) -> Option<GoalChoice> {
            view.frontiers.last().map(|&flat| GoalChoice::frontier(flat, reason))
        }
    }
    let (config, setup) = crate::common::short_cave("truth", Some(1));
    let configured = run_trial(&config, &setup, |_| {});
    let mut nothing = |_: &TickMessages<'_>| {};
    let plugged =
        run_trial_with_strategy(&config, &setup, Box::new(ClosestFrontier { recheck: false }), &mut nothing);
    assert_eq!(plugged.summary.trajectory_sha256, configured.summary.trajectory_sha256);

    let mut goals = 0;
    let mut check = |t: &TickMessages<'_>| {
        let (Some(d), Some(goal)) = (&t.explorer.decision, &t.explorer.goal) else { return };
        let last = d.frontier.last().expect("a frontier when a goal is chosen");
        let highest = last.first.offset(last.cells as i32 - 1, 0);
        assert_eq!(goal.goal_cell, highest, "tick {}", goal.tick);
        goals += 1;
    };
    let own = run_trial_with_strategy(&config, &setup, Box::new(HighestIndex), &mut check);
    assert!(goals > 0 && own.summary.trajectory_sha256 != configured.summary.trajectory_sha256);
}
