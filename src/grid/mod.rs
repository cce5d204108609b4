//! Grids, and the coordinate frames of the whole crate.
//!
//! # Frames (stated once, here)
//!
//! * **World frame** — the simulated ground truth. Metres, right-handed: `x` to the right of the map
//!   image, `y` up (towards the image's top row), headings `theta_rad` counter-clockwise from `+x`,
//!   wrapped to `(-pi, pi]`. The ROS map_server YAML `origin` is the world position of the lower-left
//!   corner of the image's bottom-left pixel, so the image's top row holds the largest `y`.
//! * **Map frame** — the frame of the robot's own map and pose estimate. A trial starts with the map
//!   frame equal to the world frame (the robot is told its start pose); with pass-through
//!   localization they stay equal, with SLAM the estimate drifts from the truth and the difference
//!   is the trajectory error.
//! * **Robot frame** — `x` forward, `y` to the left, origin at the centre of the circular footprint,
//!   which is also where the laser scanner sits. Beam angles are measured in this frame.
//! * **Grid cells** — a [`GridGeometry`] tiles a frame with square cells of `resolution_m`. The cell
//!   [`CellIndex`] `{x, y}` covers `[origin.x + x·res, origin.x + (x+1)·res) × [origin.y + y·res, …)`:
//!   column `x` grows with world `x`, row `y` grows with world `y` (row 0 is the *bottom* row, the
//!   reverse of image rows). Cells are addressed by flat index `y · width + x` in every dense array.
//!   Cell indices ([`CellIndex`]) and world points ([`crate::geometry::WorldPoint`]) are different
//!   types; the geometry converts between them.

mod cell;
mod cell_bits;
mod cell_counts;
mod cell_marks;
mod chunked_cells;
mod class_journal;
mod clearance_probe;
mod connected_cells;
mod digital_line;
mod distance_transform;
mod frontier;
mod frontier_candidates;
mod geometry;
mod obstacle_counts;
mod raytrace;
mod reachability;
mod reflection;
#[cfg(test)]
mod reflection_tests;
mod set_bits;
mod traversability;
#[cfg(test)]
mod traversability_update_tests;

pub use cell::{CellIndex, NEIGHBOURS_8};
pub use cell_bits::{CellBits, CellSet};
pub use cell_counts::{CellCounts, CountCells};
pub use cell_marks::CellMarks;
pub use chunked_cells::{CHUNK_CELLS, ChunkedCells};
pub use class_journal::ClassChanges;
pub use clearance_probe::ClearanceProbe;
pub use connected_cells::{ConnectedCells, ConnectedUpdate};
pub use digital_line::for_each_cell_on_line;
pub use distance_transform::{DistanceTransform, brute_force_squared_distance};
pub use frontier::{extract_frontiers, is_frontier};
pub use frontier_candidates::FrontierCandidates;
pub use geometry::GridGeometry;
pub use raytrace::{CellCrossing, traverse_segment};
pub use reachability::ReachabilityMap;
pub use reflection::{ReflectionGrid, UNKNOWN_PROBABILITY};
pub use set_bits::set_bits;
pub use traversability::{D_MAX_DEFAULT_M, P_FREE_DEFAULT, TraversabilityMap, TraversabilityParams, Window};
