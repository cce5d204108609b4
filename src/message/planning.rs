//! The explorer's messages: the next best view ([`Goal`], with its [`GoalReason`]), the [`Path`] to it,
//! and the [`ExplorerStatus`] of every tick ([`ExplorerState`]: exploring, no frontier left, stuck).

use super::Tick;
use crate::geometry::WorldPoint;
use crate::grid::CellIndex;
use serde::{Deserialize, Serialize};

/// Why the explorer chose a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalReason {
    /// No goal was active (start, goal reached, goal given up).
    NewGoal,
    /// Repetitive re-checking found the active goal no longer a frontier.
    Recheck,
    /// The path to the active goal became blocked by newly mapped obstacles.
    Replan,
    /// A frontier in the robot's current map segment was preferred.
    SegmentPreference,
}

impl GoalReason {
    pub fn as_str(self) -> &'static str {
        match self {
            GoalReason::NewGoal => "new_goal",
            GoalReason::Recheck => "recheck",
            GoalReason::Replan => "replan",
            GoalReason::SegmentPreference => "segment_preference",
        }
    }
}

/// The next best view: a frontier cell and its centre in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    pub tick: Tick,
    pub revision: u32,
    pub goal_cell: CellIndex,
    pub goal_in_map: WorldPoint,
    /// Length of the planned path from the robot to the goal (Dijkstra cost), metres.
    pub path_cost_m: f64,
    pub reason: GoalReason,
}

/// The planned path to the current goal, robot first, goal last, in the map frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub tick: Tick,
    /// The goal revision this path leads to.
    pub revision: u32,
    pub waypoints_in_map: Vec<WorldPoint>,
}

/// Whether the explorer still has work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExplorerState {
    Exploring,
    /// No reachable frontier cell is left: the paper's common termination criterion.
    NoFrontier,
    /// The robot made no progress through the configured number of consecutive recovery
    /// attempts: the explorer gives up (termination `stuck`).
    Stuck,
}

/// Published by the explorer on every tick, so that a consumer knows which goal and path
/// revisions belong to this tick even on ticks where no new goal or path was sent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExplorerStatus {
    pub tick: Tick,
    pub state: ExplorerState,
    /// Revision of the goal (and path) in force after this tick; 0 before the first goal.
    pub goal_revision: u32,
    /// Frontier cells found at the last frontier extraction.
    pub frontier_cells: u32,
}
