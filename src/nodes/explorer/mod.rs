//! The frontier explorer's exploration loop (Holz et al. 2010, sec. 2.2, Fig. 3): plan when a goal
//! is needed, keep the map replica up to date, choose a frontier with the strategy, follow the
//! path until the goal is reached, given up, abandoned or the path blocked. The recovery rules a
//! real robot needs beyond it are in [`recovery`] and [`escape`].

mod escape;
mod recovery;

use super::rng_stream;
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{
    CellBits, CellIndex, CellMarks, ChunkedCells, ClassChanges, ConnectedCells, FrontierCandidates,
    GridGeometry, ReachabilityMap, ReflectionGrid, TraversabilityMap, TraversabilityParams,
};
use crate::mapping::MapReplica;
use crate::message::{
    CellRun, Decision, ExplorerState, ExplorerStatus, Goal, GoalReason, MapUpdate, Path, PoseEstimate, Tick,
};
use crate::strategy::{ExplorationView, ReachNeeded, Strategy, StrategyConfig, decision_candidate};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use recovery::StuckRecovery;
pub use recovery::{
    BUMPED_AHEAD_M, BUMPED_EXPIRY_S, BUMPED_RADIUS_M, MAX_STUCK_ATTEMPTS_DEFAULT, STUCK_DISTANCE_M,
    STUCK_TIME_S, UNOBSERVABLE_RADIUS_DEFAULT_M,
};

/// The robot has reached its goal when its estimate is this close to the goal cell's centre.
pub const GOAL_TOLERANCE_DEFAULT_M: f64 = 0.15;
/// A newly mapped obstacle closer than footprint radius plus this margin to the planned path
/// makes the explorer replan (0: exactly where the footprint would touch it).
pub const PATH_BLOCK_MARGIN_DEFAULT_M: f64 = 0.0;
/// A goal not reached within `min + per_m · path length` seconds of sim time is given up.
pub const GOAL_TIMEOUT_PER_M_DEFAULT_S: f64 = 6.0;
/// See [`GOAL_TIMEOUT_PER_M_DEFAULT_S`].
pub const GOAL_TIMEOUT_MIN_DEFAULT_S: f64 = 20.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExplorerConfig {
    pub strategy: StrategyConfig,
    pub traversability: TraversabilityParams,
    pub footprint_radius_m: f64,
    pub goal_tolerance_m: f64,
    pub path_block_margin_m: f64,
    pub goal_timeout_per_m_s: f64,
    pub goal_timeout_min_s: f64,
    pub unobservable_radius_m: f64,
    /// See [`MAX_STUCK_ATTEMPTS_DEFAULT`].
    pub max_stuck_attempts: u32,
}

impl Default for ExplorerConfig {
    fn default() -> Self {
        Self {
            strategy: StrategyConfig::default(),
            traversability: TraversabilityParams::default(),
            footprint_radius_m: super::drive::FOOTPRINT_RADIUS_DEFAULT_M,
            goal_tolerance_m: GOAL_TOLERANCE_DEFAULT_M,
            path_block_margin_m: PATH_BLOCK_MARGIN_DEFAULT_M,
            goal_timeout_per_m_s: GOAL_TIMEOUT_PER_M_DEFAULT_S,
            goal_timeout_min_s: GOAL_TIMEOUT_MIN_DEFAULT_S,
            unobservable_radius_m: UNOBSERVABLE_RADIUS_DEFAULT_M,
            max_stuck_attempts: MAX_STUCK_ATTEMPTS_DEFAULT,
        }
    }
}

/// What the explorer publishes for one tick: a goal and path when it chose a new one, and its
/// status always.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorerOutput {
    pub goal: Option<Goal>,
    pub path: Option<Path>,
    pub status: ExplorerStatus,
    /// What the strategy weighed, when the explorer planned in this tick.
    pub decision: Option<Decision>,
}

struct ActiveGoal {
    flat: usize,
    /// The frontier cell the goal is to observe (the goal itself unless it is a viewpoint).
    observes: usize,
    center: WorldPoint,
    deadline_tick: Tick,
}

/// A frontier that viewpoint goals (the decision-theoretic strategy's poses near it) ended this
/// many times without observing is marked unobservable, as a frontier goal is at once: the
/// viewpoint is reached (within the goal tolerance, at whatever heading the path ended) but the
/// frontier stays unknown, and the strategy would send the robot back and forth between
/// viewpoints of it until the time cap (seen on `hospital`, dt with n = 500, seed 10: 1,182
/// goals between two pairs of cells 0.7 m apart over the last 3,000 s, with 2 frontier cells
/// left). Twice, because a viewpoint reached once may still be the best way to see it.
pub const VIEWPOINT_ATTEMPTS_MAX: u8 = 2;

/// The frontier explorer (Holz et al. 2010, sec. 2.2, Fig. 3). It keeps a replica of the
/// reflection grid from the map updates it receives, and plans only when it needs a goal: at the
/// start, when the goal is reached, given up, abandoned by the strategy, or its path blocked.
pub struct ExplorerNode {
    config: ExplorerConfig,
    dt_s: f64,
    replica: MapReplica,
    traversability: TraversabilityMap,
    reachability: ReachabilityMap,
    /// The cells the robot reaches (without path costs): what makes the frontier set exact when
    /// the path search stops early.
    connected: ConnectedCells,
    /// The cells the replica's class journal noted since the last plan.
    class_changes: Vec<u32>,
    /// The cells whose traversability the last update may have changed.
    traversable_changes: Vec<u32>,
    /// Traversable cells with an unknown neighbour, reachable or not.
    candidates: FrontierCandidates,
    /// Traversable cells, less the bump marks, plus an escape region: where the path search goes.
    passable: CellBits,
    /// The cells where `passable` differs from traversability (bump marks, escape region).
    passable_overlay: Vec<u32>,
    /// `passable` must be copied whole from traversability (which was computed whole).
    passable_whole: bool,
    /// The cells whose passability changed since the reachable set was last found.
    passable_changed: Vec<u32>,
    /// The reachable set must be found from scratch (`passable` was copied whole).
    connected_stale: bool,
    frontiers: Vec<u32>,
    /// `frontiers` as marks, for the search that stops at the closest of them (for `marks_revision`).
    frontier_marks: CellMarks,
    marks_revision: u32,
    /// The cells an escape region visited (for `escape_revision`).
    escape_visited: CellMarks,
    escape_revision: u32,
    /// Cells marked unobservable (chunked: the marks are a few discs, the map millions of cells).
    unobservable: ChunkedCells<bool>,
    /// How many of `unobservable` are set.
    unobservable_cells: u32,
    /// The cells `unobservable` discs were marked around, in marking order.
    unobservable_centres: Vec<CellIndex>,
    /// How many viewpoint goals ended with their frontier still unknown, by frontier cell.
    viewpoint_attempts: BTreeMap<u32, u8>,
    /// Cells near the current path: those marked for `goal_revision`.
    corridor: CellMarks,
    /// The current path's cells, from the robot's cell to the goal.
    path_cells: Vec<usize>,
    stuck: StuckRecovery,
    path_blocked: bool,
    strategy: Box<dyn Strategy>,
    rng: ChaCha8Rng,
    goal: Option<ActiveGoal>,
    goal_revision: u32,
    state: ExplorerState,
    plans: u64,
}

impl ExplorerNode {
    pub fn new(config: ExplorerConfig, dt_s: f64, geometry: GridGeometry, seed: u64) -> Self {
        let n = geometry.len();
        let strategy = config.strategy.build();
        Self {
            config,
            dt_s,
            replica: MapReplica::new(Self::journaled_grid(geometry), false),
            traversability: TraversabilityMap::default(),
            reachability: ReachabilityMap::default(),
            connected: ConnectedCells::default(),
            class_changes: Vec::new(),
            traversable_changes: Vec::new(),
            candidates: FrontierCandidates::default(),
            passable: CellBits::new(n),
            passable_overlay: Vec::new(),
            passable_whole: true,
            passable_changed: Vec::new(),
            connected_stale: true,
            frontiers: Vec::new(),
            frontier_marks: CellMarks::new(n),
            marks_revision: 0,
            escape_visited: CellMarks::new(n),
            escape_revision: 0,
            unobservable: ChunkedCells::new(n, false),
            unobservable_cells: 0,
            unobservable_centres: Vec::new(),
            viewpoint_attempts: BTreeMap::new(),
            corridor: CellMarks::new(n),
            path_cells: Vec::new(),
            stuck: StuckRecovery::new(),
            path_blocked: false,
            strategy,
            rng: rng_stream::rng(seed, rng_stream::EXPLORER),
            goal: None,
            goal_revision: 0,
            state: ExplorerState::Exploring,
            plans: 0,
        }
    }

    /// An empty replica grid whose class journal feeds the incremental traversability map.
    fn journaled_grid(geometry: GridGeometry) -> ReflectionGrid {
        let mut grid = ReflectionGrid::new(geometry);
        grid.enable_class_journal(TraversabilityMap::most_changes_updated(geometry.len()));
        grid
    }

    /// The explorer with `strategy` in place of the configured one: a strategy of one's own
    /// (`examples/custom_strategy.rs`). The configuration's strategy kind still names the trial.
    pub fn with_strategy(mut self, strategy: Box<dyn Strategy>) -> Self {
        self.strategy = strategy;
        self
    }

    /// Keep every insertion, so that the replica can follow the SLAM back end's rebases (see
    /// [`crate::nodes::LocalizationConfig::keeps_scan_history`]).
    pub fn with_scan_history(mut self, keep: bool) -> Self {
        self.replica.keep_history(keep);
        self
    }

    pub fn grid(&self) -> &ReflectionGrid {
        self.replica.grid()
    }

    /// The replica's grid, the explorer consumed (its per-cell planning state and the grid's
    /// class journal, which only planning reads, freed with it).
    pub fn into_grid(self) -> ReflectionGrid {
        let mut grid = self.replica.into_grid();
        grid.disable_class_journal();
        grid
    }

    /// How many times the explorer computed traversability, reachability and frontiers.
    pub fn plans(&self) -> u64 {
        self.plans
    }

    /// How many times the robot got stuck on its path and the explorer planned around.
    pub fn stuck_events(&self) -> u64 {
        self.stuck.events()
    }

    pub fn step(&mut self, estimate: &PoseEstimate, update: &MapUpdate) -> ExplorerOutput {
        let tick = estimate.tick;
        self.apply(update);
        let mut output = ExplorerOutput { goal: None, path: None, status: self.status(tick), decision: None };
        if self.state != ExplorerState::Exploring {
            return output;
        }
        let pose = estimate.pose_in_map;
        let Some(robot_flat) = self
            .replica
            .grid()
            .geometry()
            .flat_index(self.replica.grid().geometry().cell_of(pose.position()))
        else {
            return output;
        };
        let reason = match &self.goal {
            None => Some(GoalReason::NewGoal),
            Some(goal) if pose.position().distance_m(goal.center) <= self.config.goal_tolerance_m => {
                let (flat, observes) = (goal.flat, goal.observes);
                self.stuck.goal_reached();
                self.finish_goal(flat, observes);
                Some(GoalReason::NewGoal)
            }
            Some(goal) if tick >= goal.deadline_tick => {
                let (flat, observes) = (goal.flat, goal.observes);
                self.finish_goal(flat, observes);
                Some(GoalReason::NewGoal)
            }
            Some(goal) if !self.strategy.keep_goal(self.replica.grid(), goal.flat) => {
                Some(GoalReason::Recheck)
            }
            Some(_) if self.path_blocked => Some(GoalReason::Replan),
            Some(_) => None,
        };
        let reason = reason.or_else(|| self.check_stuck(tick, pose.position()).then_some(GoalReason::Replan));
        if self.stuck.attempts() >= self.config.max_stuck_attempts {
            self.state = ExplorerState::Stuck;
            self.goal = None;
            output.status = self.status(tick);
            return output;
        }
        if let Some(reason) = reason {
            self.plan(tick, pose, robot_flat, reason, &mut output);
            output.status = self.status(tick);
        }
        output
    }

    fn status(&self, tick: Tick) -> ExplorerStatus {
        ExplorerStatus {
            tick,
            state: self.state,
            goal_revision: self.goal_revision,
            frontier_cells: self.frontiers.len() as u32,
        }
    }

    /// Brings the replica up to date. A hit inside the corridor of the current path means an
    /// obstacle within the footprint of the path (at planning time every obstacle was at least
    /// d_max away): the path is blocked.
    fn apply(&mut self, update: &MapUpdate) {
        let p_free = self.config.traversability.p_free;
        let revision = self.goal_revision;
        let active = self.goal.is_some();
        let corridor = &self.corridor;
        let mut hits_in_corridor: Vec<usize> = Vec::new();
        let stats = self.replica.apply(update, |flat| {
            if active && corridor.is_marked(flat, revision) {
                hits_in_corridor.push(flat);
            }
        });
        let grid = self.replica.grid();
        if hits_in_corridor.iter().any(|&f| {
            let c = grid.get(f);
            !c.is_unknown() && c.probability() > p_free
        }) {
            self.path_blocked = true;
        }
        // A loop closure moved the map under the path: plan again on the corrected map.
        if active && stats.rebased > 0 {
            self.path_blocked = true;
        }
        for cell in &update.cells {
            let flat = cell.flat_index as usize;
            if active
                && corridor.is_marked(flat, revision)
                && !cell.counts.is_unknown()
                && cell.counts.probability() > p_free
            {
                self.path_blocked = true;
            }
        }
    }

    /// A goal ends (reached or timed out). If it is still a frontier, the cells around it are
    /// marked unobservable so that the robot does not pick them again and again; a frontier a
    /// viewpoint was to observe, after [`VIEWPOINT_ATTEMPTS_MAX`] such goals.
    fn finish_goal(&mut self, flat: usize, observes: usize) {
        self.goal = None;
        let grid = self.replica.grid();
        let (goal_is_frontier, target_is_frontier) =
            (grid.has_unknown_neighbour(flat), observes != flat && grid.has_unknown_neighbour(observes));
        if goal_is_frontier {
            self.mark_unobservable_around(flat);
        }
        if target_is_frontier {
            let attempts = self.viewpoint_attempts.entry(observes as u32).or_insert(0);
            *attempts += 1;
            if *attempts >= VIEWPOINT_ATTEMPTS_MAX {
                self.mark_unobservable_around(observes);
            }
        }
    }

    fn plan(
        &mut self,
        tick: Tick,
        pose: Pose2,
        robot_flat: usize,
        reason: GoalReason,
        output: &mut ExplorerOutput,
    ) {
        self.plans += 1;
        self.update_map_products();
        self.reach_frontiers_or_escape(robot_flat, tick);
        let geometry = *self.replica.grid().geometry();
        self.goal = None;
        self.path_blocked = false;
        let decision = output.decision.insert(Decision {
            tick,
            trigger: reason,
            choice: None,
            robot_in_map: pose,
            frontier_cells: self.frontiers.len() as u32,
            unobservable_cells: self.unobservable_cells,
            frontier: CellRun::runs_of(&self.frontiers, geometry.width),
            unobservable_centres: self.unobservable_centres.clone(),
            unobservable_radius_m: self.config.unobservable_radius_m,
            chosen: None,
            candidates: Vec::new(),
            dt: None,
            segments: None,
        });
        if self.frontiers.is_empty() {
            self.state = ExplorerState::NoFrontier;
            return;
        }
        let view = ExplorationView {
            grid: self.replica.grid(),
            traversability: &self.traversability,
            reachability: &self.reachability,
            frontiers: &self.frontiers,
            robot_flat,
            pose_in_map: pose,
        };
        let choice = self.strategy.select_goal(&view, reason, &mut self.rng);
        self.strategy.describe(&view, decision);
        let Some(choice) = choice else {
            self.state = ExplorerState::NoFrontier;
            return;
        };
        let goal_flat = choice.flat as usize;
        decision.choice = Some(choice.reason);
        decision.chosen = Some(
            decision
                .candidates
                .iter()
                .find(|c| geometry.flat_index(c.cell) == Some(goal_flat))
                .copied()
                .unwrap_or_else(|| decision_candidate(&view, choice.flat)),
        );
        let Some(cells) = self.reachability.path_to(goal_flat) else {
            self.state = ExplorerState::NoFrontier;
            return;
        };
        self.goal_revision += 1;
        let revision = self.goal_revision;
        let path_cost_m = f64::from(self.reachability.cost_cells(goal_flat)) * geometry.resolution_m;
        let timeout_s = self.config.goal_timeout_min_s + self.config.goal_timeout_per_m_s * path_cost_m;
        let goal_cell = geometry.cell_at(goal_flat);
        let center = geometry.center_of(goal_cell);
        self.goal = Some(ActiveGoal {
            flat: goal_flat,
            observes: choice.observes as usize,
            center,
            deadline_tick: tick + (timeout_s / self.dt_s).ceil() as Tick,
        });
        self.mark_corridor(&cells, revision);
        self.stuck.start_path(tick, pose.position());
        let mut waypoints_in_map: Vec<WorldPoint> =
            cells.iter().map(|&c| geometry.center_of(geometry.cell_at(c))).collect();
        if let Some(first) = waypoints_in_map.first_mut() {
            *first = pose.position();
        }
        output.goal =
            Some(Goal { tick, revision, goal_cell, goal_in_map: center, path_cost_m, reason: choice.reason });
        output.path = Some(Path { tick, revision, waypoints_in_map });
        self.path_cells = cells;
    }

    /// Brings traversability and the frontier candidates up to date with the replica, where it
    /// changed since the last plan (or from scratch, see [`TraversabilityMap::update`]).
    fn update_map_products(&mut self) {
        let listed = self.replica.take_class_changes(&mut self.class_changes) == ClassChanges::Listed;
        let grid = self.replica.grid();
        let whole = if listed {
            self.traversability.update(
                grid,
                &self.config.traversability,
                &self.class_changes,
                &mut self.traversable_changes,
            )
        } else {
            // Too many changes to list: the journal overflowed, and everything is recomputed.
            self.traversability.compute(grid, &self.config.traversability);
            true
        };
        if whole {
            self.passable_whole = true;
            self.candidates.compute(grid, &self.traversability);
        } else {
            self.candidates.update(
                grid,
                &self.traversability,
                &self.class_changes,
                &self.traversable_changes,
            );
        }
    }

    /// The frontier cells the robot reaches over the passable cells (Holz et al. 2010, Fig. 3,
    /// steps 2–4, less the unobservable ones), then Dijkstra from the robot as far as the
    /// strategy reads it.
    fn reach_frontiers(&mut self, robot_flat: usize) {
        let geometry = *self.replica.grid().geometry();
        let (width, height) = (geometry.width as usize, geometry.height as usize);
        if std::mem::take(&mut self.connected_stale) {
            self.connected.compute(width, height, &self.passable, robot_flat);
        } else {
            self.connected.update(width, height, &self.passable, robot_flat, &self.passable_changed);
        }
        self.passable_changed.clear();
        let (connected, unobservable) = (&self.connected, &self.unobservable);
        self.frontiers.clear();
        self.frontiers.extend(
            self.candidates
                .iter()
                .filter(|&flat| connected.contains(flat as usize) && !unobservable[flat as usize]),
        );
        self.frontiers.sort_unstable();
        match self.strategy.reach_needed() {
            ReachNeeded::All => self.reachability.compute(width, height, &self.passable, robot_flat),
            ReachNeeded::ClosestFrontiers(n) => {
                // A fresh revision empties the marks of the previous search.
                self.marks_revision = self.marks_revision.wrapping_add(1);
                let revision = self.marks_revision;
                for &flat in &self.frontiers {
                    self.frontier_marks.mark(flat as usize, revision);
                }
                let marks = &self.frontier_marks;
                self.reachability.compute_until(
                    width,
                    height,
                    &self.passable,
                    robot_flat,
                    |flat| marks.is_marked(flat as usize, revision),
                    n.min(self.frontiers.len()),
                );
            }
        }
    }

    /// Marks the cells within footprint radius plus margin of the path.
    fn mark_corridor(&mut self, cells: &[usize], revision: u32) {
        let geometry = *self.replica.grid().geometry();
        let p_free = self.config.traversability.p_free;
        let r_m = self.config.footprint_radius_m + self.config.path_block_margin_m;
        let r = (r_m / geometry.resolution_m).ceil() as i32;
        let mut last: Option<CellIndex> = None;
        for &flat in cells {
            let c = geometry.cell_at(flat);
            if last.is_some_and(|l| (l.x - c.x).abs() + (l.y - c.y).abs() == 0) {
                continue;
            }
            last = Some(c);
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx * dx + dy * dy <= r * r
                        && let Some(i) = geometry.flat_index(c.offset(dx, dy))
                    {
                        // Obstacles known at planning time were accepted by the planner
                        // (the escape region may pass near them); only new ones block.
                        let known = self.replica.grid().get(i);
                        if known.is_unknown() || known.probability() <= p_free {
                            self.corridor.mark(i, revision);
                        }
                    }
                }
            }
        }
    }
}
