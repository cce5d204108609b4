//! Layout → free mask → [`World`], the start pose, and the connectivity check.

use super::layout::{Layout, StartRule};
use super::{CONNECTIVITY_CLEARANCE_M, FLOORPLAN_RESOLUTION_M, FloorPlanError, OUTSIDE_MARGIN_M};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{CellIndex, GridGeometry, NEIGHBOURS_8};
use crate::world::{World, clearance_sq_cells, widest_free_pose};

/// A rasterised floor plan: the world and where its building frame's cell `(0, 0)` is in the grid.
pub(super) struct Raster {
    pub world: World,
    /// Grid cell of the building frame's `(0, 0)`.
    pub shift: (i32, i32),
}

/// Rasterises `layout` at [`FLOORPLAN_RESOLUTION_M`] with the grid's lower-left corner at the
/// world origin and [`OUTSIDE_MARGIN_M`] of solid ground around the carved area.
pub(super) fn rasterise(name: &str, layout: &Layout) -> Result<Raster, FloorPlanError> {
    let bad = |problem: String| FloorPlanError::Raster { name: name.to_string(), problem };
    let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for r in &layout.carved {
        x0 = x0.min(r.x0);
        y0 = y0.min(r.y0);
        x1 = x1.max(r.x1);
        y1 = y1.max(r.y1);
    }
    if x0 >= x1 || y0 >= y1 {
        return Err(bad("the layout carves no free space".into()));
    }
    let margin = (OUTSIDE_MARGIN_M / FLOORPLAN_RESOLUTION_M).round() as i32;
    let shift = (margin - x0, margin - y0);
    let (w, h) = ((x1 - x0 + 2 * margin) as usize, (y1 - y0 + 2 * margin) as usize);
    let mut free = vec![false; w * h];
    let mut fill = |r: &super::layout::Rect, value: bool| {
        let cx0 = (r.x0 + shift.0).clamp(0, w as i32) as usize;
        let cx1 = (r.x1 + shift.0).clamp(0, w as i32) as usize;
        let cy0 = (r.y0 + shift.1).clamp(0, h as i32) as usize;
        let cy1 = (r.y1 + shift.1).clamp(0, h as i32) as usize;
        for y in cy0..cy1 {
            free[y * w + cx0..y * w + cx1].fill(value);
        }
    };
    for r in &layout.carved {
        fill(r, true);
    }
    for r in &layout.blocked {
        fill(r, false);
    }
    let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), FLOORPLAN_RESOLUTION_M, w as u32, h as u32);
    let world = World::from_free_mask(name, geometry, free).map_err(|e| bad(e.to_string()))?;
    Ok(Raster { world, shift })
}

impl Raster {
    fn grid_cell(&self, (x, y): (i32, i32)) -> CellIndex {
        CellIndex::new(x + self.shift.0, y + self.shift.1)
    }

    /// The start pose `rule` asks for; an error if it is not free.
    pub fn start(&self, name: &str, rule: StartRule) -> Result<Pose2, FloorPlanError> {
        let g = self.world.geometry();
        let start = match rule {
            StartRule::Widest => widest_free_pose(&self.world),
            StartRule::Cell(x, y) => {
                let p = g.center_of(self.grid_cell((x, y)));
                Some(Pose2::new(p.x_m, p.y_m, 0.0))
            }
        };
        match start {
            Some(s) if self.world.is_free_point(s.position()) => Ok(s),
            _ => Err(FloorPlanError::StartNotFree { name: name.to_string() }),
        }
    }

    /// Checks that every probe of `layout` is reachable from `start` over cells whose clearance is
    /// at least [`CONNECTIVITY_CLEARANCE_M`] (8-connected).
    pub fn check_connected(&self, name: &str, layout: &Layout, start: Pose2) -> Result<(), FloorPlanError> {
        let g = *self.world.geometry();
        let reached = reachable_with_clearance(&self.world, start.position(), CONNECTIVITY_CLEARANCE_M);
        for probe in &layout.probes {
            let cell = self.grid_cell(probe.cell);
            if !g.flat_index(cell).is_some_and(|i| reached[i]) {
                let p = g.center_of(cell);
                return Err(FloorPlanError::Disconnected {
                    name: name.to_string(),
                    what: probe.label.clone(),
                    x_m: p.x_m,
                    y_m: p.y_m,
                    clearance_m: CONNECTIVITY_CLEARANCE_M,
                });
            }
        }
        Ok(())
    }
}

/// Per flat index: whether the cell is reachable from `start` (8-connected) over free cells whose
/// centre is at least `clearance_m` from the centre of every obstacle cell.
pub fn reachable_with_clearance(world: &World, start: WorldPoint, clearance_m: f64) -> Vec<bool> {
    let g = *world.geometry();
    let (w, h) = (g.width as i32, g.height as i32);
    let clearance = clearance_sq_cells(world);
    let c = clearance_m / g.resolution_m;
    // The same rounding as the traversability map: 0.30 m at 0.05 m is 36 cells², not 35.99….
    let threshold = (c * c - 1e-6).ceil().max(0.0) as f32;
    let ok = |i: usize| world.is_free_flat(i) && clearance[i] >= threshold;
    let mut reached = vec![false; g.len()];
    let mut stack = Vec::new();
    if let Some(s) = g.flat_index(g.cell_of(start)).filter(|&s| ok(s)) {
        reached[s] = true;
        stack.push(s);
    }
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w as usize) as i32, (i / w as usize) as i32);
        for (dx, dy) in NEIGHBOURS_8 {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                continue;
            }
            let j = ny as usize * w as usize + nx as usize;
            if !reached[j] && ok(j) {
                reached[j] = true;
                stack.push(j);
            }
        }
    }
    reached
}
