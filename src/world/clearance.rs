//! Clearance of a world's free cells, and the start pose of a map that comes without one.

use super::occupancy::World;
use crate::geometry::Pose2;
use crate::grid::DistanceTransform;

/// Per world cell (flat index), the squared distance in cells² between its centre and the centre
/// of the nearest obstacle cell, counting everything outside the image as obstacle (0 on
/// obstacle cells).
pub fn clearance_sq_cells(world: &World) -> Vec<f32> {
    let g = world.geometry();
    let (w, h) = (g.width as usize, g.height as usize);
    let mut edt = DistanceTransform::default();
    edt.compute(w, h, |i| !world.is_free_flat(i));
    let mut out = edt.squared_distance_cells().to_vec();
    for (i, d) in out.iter_mut().enumerate() {
        let (x, y) = (i % w, i / w);
        let border = (x + 1).min(w - x).min(y + 1).min(h - y) as f32;
        *d = d.min(border * border);
    }
    out
}

/// The free pose with the largest clearance (ties to the lowest flat cell index), heading 0: the
/// start of a map that comes without one, and what `--start auto` asks for. `None` if the world
/// has no free cell.
pub fn widest_free_pose(world: &World) -> Option<Pose2> {
    let g = world.geometry();
    let clearance = clearance_sq_cells(world);
    let mut best: Option<(f32, usize)> = None;
    for (i, &c) in clearance.iter().enumerate() {
        if world.is_free_flat(i) && best.is_none_or(|(b, _)| c > b) {
            best = Some((c, i));
        }
    }
    best.map(|(_, i)| {
        let p = g.center_of(g.cell_at(i));
        Pose2::new(p.x_m, p.y_m, 0.0)
    })
}
