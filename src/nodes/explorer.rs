use super::rng_stream;
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{
    CellIndex, CellMarks, GridGeometry, ReachabilityMap, ReflectionGrid, TraversabilityMap,
    TraversabilityParams, extract_frontiers,
};
use crate::mapping::MapReplica;
use crate::message::{ExplorerState, ExplorerStatus, Goal, GoalReason, MapUpdate, Path, PoseEstimate, Tick};
use crate::strategy::{ExplorationView, Strategy, StrategyConfig};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The robot has reached its goal when its estimate is this close to the goal cell's centre.
pub const GOAL_TOLERANCE_DEFAULT_M: f64 = 0.15;
/// A newly mapped obstacle closer than footprint radius plus this margin to the planned path
/// makes the explorer replan (0: exactly where the footprint would touch it).
pub const PATH_BLOCK_MARGIN_DEFAULT_M: f64 = 0.0;
/// A goal not reached within `min + per_m · path length` seconds of sim time is given up.
pub const GOAL_TIMEOUT_PER_M_DEFAULT_S: f64 = 6.0;
/// See [`GOAL_TIMEOUT_PER_M_DEFAULT_S`].
pub const GOAL_TIMEOUT_MIN_DEFAULT_S: f64 = 20.0;
/// Frontier cells within this distance of a goal that was reached (or given up) while still a
/// frontier are not chosen again: their unknown neighbours cannot be observed from there.
pub const UNOBSERVABLE_RADIUS_DEFAULT_M: f64 = 0.25;
/// The robot has made no progress when its estimate stayed within this distance...
pub const STUCK_DISTANCE_M: f64 = 0.05;
/// ... for this long while following a path: it is stuck (wedged against something its map
/// shows thinner or elsewhere than it is, such as furniture legs smeared by pose noise).
pub const STUCK_TIME_S: f64 = 5.0;
/// A stuck robot marks the path ahead of it impassable, as a bumper hit would: a disc of this
/// radius centred this far along the path.
pub const BUMPED_RADIUS_M: f64 = 0.15;
pub const BUMPED_AHEAD_M: f64 = 0.25;
/// Cells marked so are impassable for this long, then tried again.
pub const BUMPED_EXPIRY_S: f64 = 60.0;
/// A stuck event farther than this from the first of the current series of stuck events starts a
/// new series: the robot got somewhere in between.
pub const STUCK_SERIES_RESET_M: f64 = 1.0;
/// Consecutive stuck events (each after [`STUCK_TIME_S`] without progress, each followed by a
/// replan around the marked cells) within [`STUCK_SERIES_RESET_M`] and without reaching a goal,
/// after which the explorer gives up with termination `stuck`: 12 attempts are at least a minute
/// of sim time, enough to try every way around a blockage a bumper would find, and the trial
/// ends well before any time cap instead of staying wedged for an hour.
pub const MAX_STUCK_ATTEMPTS_DEFAULT: u32 = 12;
/// Bound on the escape region grown from a robot that stands outside traversable space
/// (about 25 m² at 5 cm cells).
pub const ESCAPE_MAX_CELLS: usize = 10_000;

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
}

struct ActiveGoal {
    flat: usize,
    center: WorldPoint,
    deadline_tick: Tick,
}

/// The frontier explorer (Holz et al. 2010, sec. 2.2, Fig. 3). It keeps a replica of the
/// reflection grid from the map updates it receives, and plans only when it needs a goal: at the
/// start, when the goal is reached, given up, abandoned by the strategy, or its path blocked.
pub struct ExplorerNode {
    config: ExplorerConfig,
    dt_s: f64,
    replica: MapReplica,
    traversability: TraversabilityMap,
    reachability: ReachabilityMap,
    passable: Vec<bool>,
    frontiers: Vec<u32>,
    unobservable: Vec<bool>,
    /// Cells near the current path: those marked for `goal_revision`.
    corridor: CellMarks,
    /// The current path's cells, from the robot's cell to the goal.
    path_cells: Vec<usize>,
    /// Where and when the robot last made progress along its path.
    progress_anchor: (Tick, WorldPoint),
    /// `bumped_until[i] > tick`: cell `i` is impassable (the path ran through it when the robot
    /// got stuck). Ticks as `u32` (13 years at 10 Hz; later ones saturate): one per map cell, so
    /// half the memory of a [`Tick`] (20 MB fewer on a 100 m × 115 m map at 5 cm).
    bumped_until: Vec<u32>,
    stuck_events: u64,
    /// The current series of stuck events: how many, and where the first was.
    stuck_series: (u32, WorldPoint),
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
            replica: MapReplica::new(ReflectionGrid::new(geometry), false),
            traversability: TraversabilityMap::default(),
            reachability: ReachabilityMap::default(),
            passable: vec![false; n],
            frontiers: Vec::new(),
            unobservable: vec![false; n],
            corridor: CellMarks::new(n),
            path_cells: Vec::new(),
            progress_anchor: (0, WorldPoint::new(f64::NAN, f64::NAN)),
            bumped_until: vec![0; n],
            stuck_events: 0,
            stuck_series: (0, WorldPoint::new(f64::NAN, f64::NAN)),
            path_blocked: false,
            strategy,
            rng: rng_stream::rng(seed, rng_stream::EXPLORER),
            goal: None,
            goal_revision: 0,
            state: ExplorerState::Exploring,
            plans: 0,
        }
    }

    /// Keep every insertion, so that the replica can follow the SLAM back end's rebases (see
    /// [`crate::nodes::LocalizationConfig::keeps_scan_history`]).
    pub fn with_scan_history(mut self, keep: bool) -> Self {
        self.replica = MapReplica::new(self.replica.grid().clone(), keep);
        self
    }

    pub fn grid(&self) -> &ReflectionGrid {
        self.replica.grid()
    }

    /// How many times the explorer computed traversability, reachability and frontiers.
    pub fn plans(&self) -> u64 {
        self.plans
    }

    /// How many times the robot got stuck on its path and the explorer planned around.
    pub fn stuck_events(&self) -> u64 {
        self.stuck_events
    }

    pub fn step(&mut self, estimate: &PoseEstimate, update: &MapUpdate) -> ExplorerOutput {
        let tick = estimate.tick;
        self.apply(update);
        let mut output = ExplorerOutput { goal: None, path: None, status: self.status(tick) };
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
                let flat = goal.flat;
                self.stuck_series.0 = 0;
                self.finish_goal(flat);
                Some(GoalReason::NewGoal)
            }
            Some(goal) if tick >= goal.deadline_tick => {
                let flat = goal.flat;
                self.finish_goal(flat);
                Some(GoalReason::NewGoal)
            }
            Some(goal) if !self.strategy.keep_goal(self.replica.grid(), goal.flat) => {
                Some(GoalReason::Recheck)
            }
            Some(_) if self.path_blocked => Some(GoalReason::Replan),
            Some(_) => None,
        };
        let reason = reason.or_else(|| self.check_stuck(tick, pose.position()).then_some(GoalReason::Replan));
        if self.stuck_series.0 >= self.config.max_stuck_attempts {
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
    /// marked unobservable so that the robot does not pick them again and again.
    fn finish_goal(&mut self, flat: usize) {
        self.goal = None;
        if self.replica.grid().has_unknown_neighbour(flat) {
            self.mark_unobservable_around(flat);
        }
    }

    /// Marks the cells within [`ExplorerConfig::unobservable_radius_m`] of `flat` unobservable.
    fn mark_unobservable_around(&mut self, flat: usize) {
        let geometry = *self.replica.grid().geometry();
        let r = (self.config.unobservable_radius_m / geometry.resolution_m).ceil() as i32;
        let c = geometry.cell_at(flat);
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    if let Some(i) = geometry.flat_index(c.offset(dx, dy)) {
                        self.unobservable[i] = true;
                    }
                }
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
        self.traversability.compute(self.replica.grid(), &self.config.traversability);
        self.fill_passable(robot_flat, tick);
        let geometry = *self.replica.grid().geometry();
        self.reach_frontiers(robot_flat);
        if self.frontiers.is_empty() {
            // The robot may stand in a pocket of traversable space cut off by clutter (or the
            // escape region may have led only into one). Before concluding that nothing is left,
            // let it pass through every known-free cell around it where its footprint fits,
            // still avoiding the cells it bumped into.
            self.grow_escape_region(robot_flat, self.footprint_fit_m(), false, tick);
            self.reach_frontiers(robot_flat);
        }
        let behind_bump_marks =
            self.frontiers.is_empty() && self.bumped_until.iter().any(|&until| u64::from(until) > tick);
        let squeezing = !self.traversability.is_traversable(robot_flat);
        if behind_bump_marks && squeezing && self.stuck_series.0 >= self.config.max_stuck_attempts.div_ceil(2)
        {
            // Half the attempts spent in a passage the map shows barely wide enough (the robot
            // stands closer than d_max to what is mapped), and only through where it bumped
            // would it reach a frontier: the passage is narrower in the world than in the map
            // (furniture legs the map shows a cell farther apart than they are). Give the goal
            // up as unobservable and keep the marks; with nothing else left this is
            // `no_frontier`. A robot blocked in open space, where the map shows nothing that
            // could be a cell off, is wedged by what the map misses: that goes on to `Stuck`.
            if let Some(goal) = &self.goal {
                let flat = goal.flat;
                self.mark_unobservable_around(flat);
            }
        } else if behind_bump_marks {
            // The robot's own bump marks may box it in (also after a goal was reached since
            // they were set): forget them before concluding that nothing is left (if it is
            // still wedged, the stuck series goes on to `Stuck`).
            self.bumped_until.iter_mut().for_each(|t| *t = 0);
            self.fill_passable(robot_flat, tick);
            self.reach_frontiers(robot_flat);
            if self.frontiers.is_empty() {
                self.grow_escape_region(robot_flat, self.footprint_fit_m(), false, tick);
                self.reach_frontiers(robot_flat);
            }
        }
        if self.frontiers.is_empty() {
            // Last, gaps where the footprint fits only at the map's resolution (the nearest
            // obstacle cell's centre exactly a radius away): the robot may well pass them.
            self.grow_escape_region(robot_flat, self.config.footprint_radius_m, false, tick);
            self.reach_frontiers(robot_flat);
        }
        self.goal = None;
        self.path_blocked = false;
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
        let Some(choice) = self.strategy.select_goal(&view, reason, &mut self.rng) else {
            self.state = ExplorerState::NoFrontier;
            return;
        };
        let goal_flat = choice.flat as usize;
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
            center,
            deadline_tick: tick + (timeout_s / self.dt_s).ceil() as Tick,
        });
        self.mark_corridor(&cells, revision);
        self.progress_anchor = (tick, pose.position());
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

    /// Whether the robot has made no progress for [`STUCK_TIME_S`]; if so, marks the path ahead
    /// of it impassable for [`BUMPED_EXPIRY_S`] so that the replan goes around.
    fn check_stuck(&mut self, tick: Tick, position: WorldPoint) -> bool {
        let (since, anchor) = self.progress_anchor;
        // NaN (no anchor yet) counts as progress.
        let moved_m = position.distance_m(anchor);
        if moved_m.is_nan() || moved_m > STUCK_DISTANCE_M {
            self.progress_anchor = (tick, position);
            return false;
        }
        if ((tick - since) as f64) * self.dt_s < STUCK_TIME_S {
            return false;
        }
        self.progress_anchor = (tick, position);
        self.stuck_events += 1;
        let (count, first) = self.stuck_series;
        // NaN (no series yet) starts one.
        self.stuck_series = if count > 0 && position.distance_m(first) <= STUCK_SERIES_RESET_M {
            (count + 1, first)
        } else {
            (1, position)
        };
        let geometry = *self.replica.grid().geometry();
        let ahead = self
            .path_cells
            .iter()
            .map(|&c| geometry.center_of(geometry.cell_at(c)))
            .find(|p| p.distance_m(position) >= BUMPED_AHEAD_M);
        let ahead = match (ahead, self.path_cells.last()) {
            (Some(ahead), _) => ahead,
            // The goal lies closer than that and the robot cannot get there: whatever hides its
            // unknown neighbours is in the way. Give it up as unobservable, and mark the spot.
            (None, Some(&goal_flat)) => {
                self.mark_unobservable_around(goal_flat);
                geometry.center_of(geometry.cell_at(goal_flat))
            }
            (None, None) => return true,
        };
        let robot_cell = geometry.cell_of(position);
        let until = u32::try_from(tick + (BUMPED_EXPIRY_S / self.dt_s).ceil() as Tick).unwrap_or(u32::MAX);
        let r = (BUMPED_RADIUS_M / geometry.resolution_m).ceil() as i32;
        let c = geometry.cell_of(ahead);
        for dy in -r..=r {
            for dx in -r..=r {
                let cell = c.offset(dx, dy);
                if cell == robot_cell || geometry.center_of(cell).distance_m(ahead) > BUMPED_RADIUS_M {
                    continue;
                }
                if let Some(i) = geometry.flat_index(cell) {
                    self.bumped_until[i] = until;
                }
            }
        }
        true
    }

    /// Traversable cells, plus, when the robot itself stands on a cell that is not traversable
    /// (closer than d_max to an obstacle), an escape region: known-free cells where its footprint
    /// fits, grown breadth-first from the robot until it meets traversable space (at most
    /// [`ESCAPE_MAX_CELLS`] cells).
    fn fill_passable(&mut self, robot_flat: usize, tick: Tick) {
        self.passable.copy_from_slice(self.traversability.traversable());
        for (p, &until) in self.passable.iter_mut().zip(&self.bumped_until) {
            *p &= u64::from(until) <= tick;
        }
        if self.passable[robot_flat] {
            return;
        }
        // First where the footprint fits; if that region never meets traversable space, any
        // known-free cell (the robot got here, so it can get back).
        for min_clearance_m in [self.footprint_fit_m(), 0.0] {
            if self.grow_escape_region(robot_flat, min_clearance_m, true, tick) {
                return;
            }
        }
    }

    /// The clearance of a cell (between cell centres) at which the footprint surely fits: its
    /// radius plus half a cell's diagonal, since the nearest obstacle cell's edge may lie that
    /// much closer than its centre.
    fn footprint_fit_m(&self) -> f64 {
        let resolution_m = self.replica.grid().geometry().resolution_m;
        self.config.footprint_radius_m + resolution_m * std::f64::consts::FRAC_1_SQRT_2
    }

    /// Dijkstra from the robot over the passable cells, then the frontiers it reaches.
    fn reach_frontiers(&mut self, robot_flat: usize) {
        let geometry = *self.replica.grid().geometry();
        self.reachability.compute(
            geometry.width as usize,
            geometry.height as usize,
            &self.passable,
            robot_flat,
        );
        self.find_frontiers();
    }

    /// Extracts the frontier cells of the current reachability map, less the unobservable ones.
    fn find_frontiers(&mut self) {
        extract_frontiers(self.replica.grid(), &self.traversability, &self.reachability, &mut self.frontiers);
        let unobservable = &self.unobservable;
        self.frontiers.retain(|&f| !unobservable[f as usize]);
    }

    /// Grows the escape region; true if it reached a traversable cell. With `stop_at_traversable`
    /// false it grows on to [`ESCAPE_MAX_CELLS`] cells.
    fn grow_escape_region(
        &mut self,
        robot_flat: usize,
        min_clearance_m: f64,
        stop_at_traversable: bool,
        tick: Tick,
    ) -> bool {
        let geometry = *self.replica.grid().geometry();
        let p_free = self.config.traversability.p_free;
        let mut visited = vec![false; geometry.len()];
        visited[robot_flat] = true;
        self.passable[robot_flat] = true;
        let mut queue = std::collections::VecDeque::from([robot_flat]);
        let mut grown = 1;
        while let Some(i) = queue.pop_front() {
            if stop_at_traversable && self.traversability.is_traversable(i) {
                return true;
            }
            if grown >= ESCAPE_MAX_CELLS {
                return false;
            }
            let c = geometry.cell_at(i);
            for (dx, dy) in crate::grid::NEIGHBOURS_8 {
                let Some(n) = geometry.flat_index(c.offset(dx, dy)) else { continue };
                let counts = self.replica.grid().get(n);
                if !visited[n]
                    && u64::from(self.bumped_until[n]) <= tick
                    && !counts.is_unknown()
                    && counts.probability() <= p_free
                    && self.traversability.clearance_m(n) >= min_clearance_m
                {
                    visited[n] = true;
                    self.passable[n] = true;
                    grown += 1;
                    queue.push_back(n);
                }
            }
        }
        false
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
                    if dx * dx + dy * dy <= r * r {
                        if let Some(i) = geometry.flat_index(c.offset(dx, dy)) {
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
}
