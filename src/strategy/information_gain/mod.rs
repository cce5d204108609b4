//! Expected information gain of a range scan (Holz et al. 2010, sec. 3.2): the decrease of map
//! entropy `H = −Σ [p ln p + (1 − p) ln(1 − p)]` (natural log, nats) when a scan taken at a pose is
//! simulated on the current reflection grid and integrated with the crate's own ray model.
//!
//! # The simulated scan
//!
//! Every beam of the [`LaserConfig`] (`angle_min_rad() + i · angle_increment_rad()` from the pose's
//! heading) is cast from the pose through the *current* grid, with the cell traversal of
//! [`ReflectionGrid::integrate_beam`] (towards the range-maximum point):
//!
//! * it stops at the first cell the current map holds to be an obstacle — observed with
//!   reflection probability `p > 0.5` (`#hits > #misses`: the map thinks a beam is more likely
//!   reflected there than not) — and that cell gets a hit;
//! * every cell before it gets a miss, unknown cells included (unknown space is assumed free and
//!   is observed);
//! * a beam that meets no obstacle counts misses up to the range maximum, its end cell included,
//!   exactly like a `+inf` reading in [`crate::mapping::integrate_scan`]; a beam that leaves the
//!   grid stops there.
//!
//! Cells touched by several beams accumulate several counts, as a real integration would. Only
//! touched cells change, so the gain is summed over them alone. Misses only ever go to cells with
//! `p ≤ 0.5` and hits to cells with `p > 0.5`, so every touched cell moves towards certainty: the
//! gain per cell lies in `[0, ln 2]`, an unknown cell gains exactly `ln 2` (it ends with `p = 0`,
//! however many beams pass it), and a cell already at `p = 0` or `p = 1` gains nothing.
//!
//! # How it is computed
//!
//! [`ScanSimulator::new`] reduces the grid once (O(cells)) to one byte per cell — unknown,
//! uncertain free, uncertain obstacle, stop (`p = 1`, and a ring around the grid so that beams need
//! no bounds test), or certain free with its chessboard distance to the nearest other cell — and a
//! summed-area table of the cells that are not certain. A scan then costs about one integer step
//! per cell its beams pass outside open known-free space:
//!
//! * the traversal is Amanatides & Woo's, as in `integrate_beam`, with the boundary-crossing
//!   parameters in fixed point (2⁻⁵², about the precision `f64` has near 1) instead of `f64`: the
//!   same cells, except where a beam passes within rounding of a cell corner (there the two
//!   disagree on which neighbour comes first, as two float evaluation orders would);
//! * in a certain-free cell at distance `d ≥ 8` from anything else the beam jumps `d − 2` cells
//!   ahead (exact in fixed point): the cells it skips are certain-free and would change nothing;
//! * unknown cells are marked with the scan's stamp and counted once at the end.
//!
//! [`ScanSimulator::gain_upper_bound`] bounds a scan's gain without casting it (`ln 2` per
//! uncertain or unknown cell in the scan's wedge), and [`ScanSimulator::scan_gain_if`] gives up
//! half-way when a bound shows the scan cannot be worth finishing: the decision-theoretic strategy
//! uses both to skip candidates that cannot win, without changing its choice.

mod beam_cast;
mod cell_class;
mod entropy;
mod scan_simulator;
#[cfg(test)]
mod tests;

pub use entropy::{binary_entropy_nats, cell_entropy_nats, map_entropy_nats};
pub use scan_simulator::{GainScratch, ScanSimulator};

use crate::geometry::{LaserConfig, Pose2};
use crate::grid::ReflectionGrid;

/// What one simulated scan would do to the map.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScanGain {
    /// The expected information gain `I(p) = H(before) − H(after)`, nats (≥ 0).
    pub gain_nats: f64,
    /// Distinct unknown cells the scan would observe (each gains exactly `ln 2`).
    pub unknown_cells: usize,
    /// Distinct observed cells with `0 < p < 1` whose counts the scan would change.
    pub uncertain_cells: usize,
}

/// The expected information gain `I(p)` in nats of a scan by `sensor` taken at `pose_in_map`,
/// simulated on `grid` as described in the module docs. Prepares `scratch` for `grid` first
/// (O(cells)): to score many poses on one map, use one [`ScanSimulator`].
pub fn expected_information_gain(
    grid: &ReflectionGrid,
    pose_in_map: Pose2,
    sensor: &LaserConfig,
    scratch: &mut GainScratch,
) -> f64 {
    ScanSimulator::new(grid, scratch).expected_information_gain(pose_in_map, sensor)
}

/// [`expected_information_gain`] with the counts of cells the scan would change.
pub fn simulate_scan_gain(
    grid: &ReflectionGrid,
    pose_in_map: Pose2,
    sensor: &LaserConfig,
    scratch: &mut GainScratch,
) -> ScanGain {
    ScanSimulator::new(grid, scratch).scan_gain(pose_in_map, sensor)
}
