//! [`run_scaling`]: whole exploration ticks timed against the size of the world (issue 16, "a
//! scaling benchmark"). Synthetic office floors from 10⁵ to 10⁷ free cells ([`office_blocks`])
//! and any worlds the caller adds each run `closest-rr` with the true pose for the same number of
//! ticks; planning whose cost does not grow with the map gives the same µs per tick on all of
//! them. Each point's answer is checked: the trial ran every tick, planned, and drove.

use crate::config::{TrialConfig, TrialFile};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::GridGeometry;
use crate::nodes::LocalizationMode;
use crate::runtime::{TrialSetup, run_trial};
use crate::strategy::StrategyKind;
use crate::world::World;
use serde::Serialize;
use std::sync::Arc;

use super::BenchError;

/// Side of one office block: a 2 m corridor along its bottom and its left, and four rooms.
pub const BLOCK_SIDE_M: f64 = 10.0;
/// Cell size of the office floors: the planning grid's default.
pub const SCALING_RESOLUTION_M: f64 = 0.05;
/// Blocks per side of the default points: about 0.15, 0.34, 0.95, 2.4, 4.6 and 9.7 million free
/// cells (10⁵ to 10⁷).
pub const SCALING_BLOCKS_DEFAULT: [u32; 6] = [2, 3, 5, 8, 11, 16];
/// Ticks each point runs (100 s of sim time at the default 0.1 s tick).
pub const SCALING_TICKS_DEFAULT: u64 = 1000;

const CORRIDOR_CELLS: usize = 40;
const WALL_CELLS: usize = 3;
const DOOR_CELLS: usize = 20;
const MARGIN_CELLS: usize = 10;

/// An office floor of `n × n` blocks at [`SCALING_RESOLUTION_M`], with its start pose in the
/// corridor of the lower-left block. Each block of [`BLOCK_SIDE_M`] has a 2 m corridor along its
/// bottom and its left (the corridors of all blocks form a grid) and four rooms behind 0.15 m
/// walls: the two lower rooms open onto the bottom corridor, the upper-left onto the left one and
/// the upper-right into the room below it, through 1 m doors.
pub fn office_blocks(n: u32) -> (World, Pose2) {
    let side = (BLOCK_SIDE_M / SCALING_RESOLUTION_M).round() as usize;
    let cells = n as usize * side + 2 * MARGIN_CELLS;
    let mut free = vec![false; cells * cells];
    let mut carve = |x0: usize, y0: usize, x1: usize, y1: usize| {
        for y in y0..y1 {
            free[(y + MARGIN_CELLS) * cells + x0 + MARGIN_CELLS
                ..(y + MARGIN_CELLS) * cells + x1 + MARGIN_CELLS]
                .fill(true);
        }
    };
    let (c, t, d) = (CORRIDOR_CELLS, WALL_CELLS, DOOR_CELLS);
    let mid = c + (side - c) / 2;
    for by in 0..n as usize {
        for bx in 0..n as usize {
            let (x, y) = (bx * side, by * side);
            carve(x, y, x + side, y + c);
            carve(x, y, x + c, y + side);
            // Rooms: [c + t, mid) and [mid + t, side − t) on each axis.
            let spans = [(c + t, mid), (mid + t, side - t)];
            for &(rx0, rx1) in &spans {
                for &(ry0, ry1) in &spans {
                    carve(x + rx0, y + ry0, x + rx1, y + ry1);
                }
            }
            let door = |a: usize, b: usize| (a + b) / 2 - d / 2;
            let (left, right) = (door(spans[0].0, spans[0].1), door(spans[1].0, spans[1].1));
            let high = right;
            carve(x + left, y + c, x + left + d, y + c + t); // lower left → corridor
            carve(x + right, y + c, x + right + d, y + c + t); // lower right → corridor
            carve(x + c, y + high, x + c + t, y + high + d); // upper left → left corridor
            carve(x + right, y + mid, x + right + d, y + mid + t); // upper right → lower right
        }
    }
    let geometry =
        GridGeometry::new(WorldPoint::new(0.0, 0.0), SCALING_RESOLUTION_M, cells as u32, cells as u32);
    let world = World::from_free_mask(&format!("office-blocks-{n}x{n}"), geometry, free)
        .expect("the office floor's mask matches its grid");
    let start_m = (MARGIN_CELLS as f64 + c as f64 / 2.0) * SCALING_RESOLUTION_M;
    (world, Pose2::new(start_m + 3.0, start_m, 0.0))
}

/// One world's figures.
#[derive(Debug, Clone, Serialize)]
pub struct ScalingPoint {
    pub world: String,
    /// Free cells of the world at its own resolution.
    pub free_cells: usize,
    /// Cells of the planning grid.
    pub grid_cells: usize,
    pub ticks: u64,
    pub plans: u64,
    /// Wall time of the ticks (setup excluded), per tick.
    pub us_per_tick: f64,
    /// The explorer node's time per tick (its map replica and its plans).
    pub explorer_us_per_tick: f64,
    /// The explorer node's time divided by its plans: an upper bound on one plan's cost.
    pub explorer_ms_per_plan: f64,
    /// The explorer's step in the ticks it planned: median and p99.
    pub plan_ms_median: f64,
    pub plan_ms_p99: f64,
    pub times_real_time: f64,
    /// This process's peak resident memory after the point (`VmHWM`); points run smallest first,
    /// so it is the largest point's so far. 0 where /proc is not available.
    pub peak_rss_kib: u64,
    pub path_length_m: f64,
    pub trajectory_sha256: String,
}

/// Runs `closest-rr` with the true pose for `ticks` ticks on each world, in the order given.
pub fn run_scaling(worlds: &[(Arc<World>, Pose2)], ticks: u64) -> Result<Vec<ScalingPoint>, BenchError> {
    let wrong = |s: String| BenchError::WrongAnswer(s);
    let mut points = Vec::new();
    for (world, start) in worlds {
        let mut config = TrialConfig::resolve(&TrialFile::default()).map_err(|e| wrong(e.to_string()))?;
        config.world = world.name().to_string();
        config.strategy = StrategyKind::ClosestRr;
        config.explorer.strategy.kind = StrategyKind::ClosestRr;
        config.localization.mode = LocalizationMode::Truth;
        config.sim_time_cap_s = ticks as f64 * config.dt_s;
        let setup = TrialSetup::new(world.clone(), *start, &config).map_err(|e| wrong(e.to_string()))?;
        let result = run_trial(&config, &setup, |_| {});
        let s = &result.summary;
        if s.ticks < ticks || s.plans == 0 || s.path_length_m <= 0.0 {
            return Err(wrong(format!(
                "{}: {} ticks of {ticks}, {} plans, {:.2} m driven ({})",
                s.world, s.ticks, s.plans, s.path_length_m, s.termination_detail
            )));
        }
        let explorer = result.summary.timing_ms.get("explorer").copied().unwrap_or_default();
        let (explorer_ms, plan_ms) = (explorer.total_ms, explorer.plan_ms.unwrap_or_default());
        points.push(ScalingPoint {
            world: s.world.clone(),
            free_cells: world.free_cell_count(),
            grid_cells: config.map_geometry(world).len(),
            ticks: s.ticks,
            plans: s.plans,
            us_per_tick: s.wall_time_s * 1e6 / s.ticks as f64,
            explorer_us_per_tick: explorer_ms * 1e3 / s.ticks as f64,
            explorer_ms_per_plan: explorer_ms / s.plans as f64,
            plan_ms_median: plan_ms.median_ms,
            plan_ms_p99: plan_ms.p99_ms,
            times_real_time: s.sim_time_s / s.wall_time_s,
            peak_rss_kib: crate::runtime::ProcessMemory::now().map_or(0, |m| m.peak_resident_kib),
            path_length_m: s.path_length_m,
            trajectory_sha256: s.trajectory_sha256.clone(),
        });
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::floorplan::reachable_with_clearance;

    #[test]
    fn an_office_floor_is_connected_and_grows_with_its_blocks() {
        let (small, start) = office_blocks(2);
        let (large, _) = office_blocks(3);
        let per_block = small.free_cell_count() as f64 / 4.0;
        assert!((30_000.0..45_000.0).contains(&per_block), "{per_block} free cells per block");
        assert!((large.free_cell_count() as f64 / 9.0 - per_block).abs() < 1.0);
        assert!(small.is_free_point(start.position()));
        // Every free cell is reachable from the start with the paper's clearance, but for the
        // cells too close to the walls.
        let reached = reachable_with_clearance(&small, start.position(), 0.30);
        let reached_cells = reached.iter().filter(|&&r| r).count();
        assert!(reached_cells as f64 > 0.6 * small.free_cell_count() as f64, "{reached_cells}");
        // The centre of each room of the upper-right block is reached.
        let g = small.geometry();
        for (x_m, y_m) in [(13.25, 13.25), (17.25, 13.25), (13.25, 17.25), (17.25, 17.25)] {
            let flat = g.flat_index(g.cell_of(WorldPoint::new(x_m + 0.5, y_m + 0.5))).unwrap();
            assert!(reached[flat], "room at ({x_m}, {y_m})");
        }
    }
}
