//! Exact cell traversal of a segment (Amanatides & Woo, "A Fast Voxel Traversal Algorithm", 1987).

use super::{CellIndex, GridGeometry};
use crate::geometry::WorldPoint;
use std::ops::ControlFlow;

/// One cell that a segment passes through, with the distance from the segment's start at which
/// the segment enters it (0 for the start cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellCrossing {
    pub cell: CellIndex,
    pub t_enter_m: f64,
}

/// Visits, in order, every cell that the segment `from → to` passes through, from the cell of
/// `from` to the cell of `to` (both included), also cells outside the grid (the caller decides what
/// outside means). Stops early when `visit` returns `ControlFlow::Break`. Where the segment passes
/// exactly through a cell corner it steps in `x` first, so consecutive cells always share an edge.
pub fn traverse_segment<F>(geometry: &GridGeometry, from: WorldPoint, to: WorldPoint, mut visit: F)
where
    F: FnMut(CellCrossing) -> ControlFlow<()>,
{
    let res = geometry.resolution_m;
    let gx0 = (from.x_m - geometry.origin.x_m) / res;
    let gy0 = (from.y_m - geometry.origin.y_m) / res;
    let gx1 = (to.x_m - geometry.origin.x_m) / res;
    let gy1 = (to.y_m - geometry.origin.y_m) / res;
    if !(gx0.is_finite() && gy0.is_finite() && gx1.is_finite() && gy1.is_finite()) {
        return;
    }
    let dx = gx1 - gx0;
    let dy = gy1 - gy0;
    let length_m = (dx * dx + dy * dy).sqrt() * res;

    let mut cell = CellIndex::new(gx0.floor() as i32, gy0.floor() as i32);
    let end = CellIndex::new(gx1.floor() as i32, gy1.floor() as i32);

    let (step_x, mut t_max_x, t_delta_x) = axis_setup(gx0, dx);
    let (step_y, mut t_max_y, t_delta_y) = axis_setup(gy0, dy);
    let max_steps = (end.x - cell.x).unsigned_abs() + (end.y - cell.y).unsigned_abs();

    let mut t = 0.0;
    for _ in 0..=max_steps {
        if visit(CellCrossing { cell, t_enter_m: t * length_m }).is_break() || cell == end {
            return;
        }
        if t_max_x <= t_max_y {
            t = t_max_x;
            t_max_x += t_delta_x;
            cell.x += step_x;
        } else {
            t = t_max_y;
            t_max_y += t_delta_y;
            cell.y += step_y;
        }
    }
}

/// Step direction, parameter of the first boundary crossing, and parameter per cell along one axis
/// (parameters run from 0 at `from` to 1 at `to`).
fn axis_setup(start: f64, delta: f64) -> (i32, f64, f64) {
    if delta > 0.0 {
        (1, (start.floor() + 1.0 - start) / delta, 1.0 / delta)
    } else if delta < 0.0 {
        (-1, (start - start.floor()) / -delta, -1.0 / delta)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(g: &GridGeometry, a: (f64, f64), b: (f64, f64)) -> Vec<CellCrossing> {
        let mut out = Vec::new();
        traverse_segment(g, WorldPoint::new(a.0, a.1), WorldPoint::new(b.0, b.1), |c| {
            out.push(c);
            ControlFlow::Continue(())
        });
        out
    }

    #[test]
    fn horizontal_segment_visits_each_cell_once() {
        let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 10, 10);
        let v = cells(&g, (0.5, 2.5), (4.25, 2.5));
        let xs: Vec<i32> = v.iter().map(|c| c.cell.x).collect();
        assert_eq!(xs, vec![0, 1, 2, 3, 4]);
        assert!(v.iter().all(|c| c.cell.y == 2));
        assert!((v[1].t_enter_m - 0.5).abs() < 1e-12);
        assert!((v[4].t_enter_m - 3.5).abs() < 1e-12);
    }

    #[test]
    fn diagonal_segment_is_edge_connected_and_ends_in_end_cell() {
        let g = GridGeometry::new(WorldPoint::new(-2.0, -2.0), 0.1, 40, 40);
        let v = cells(&g, (-1.93, -1.71), (0.87, 1.14));
        for w in v.windows(2) {
            let d = (w[1].cell.x - w[0].cell.x).abs() + (w[1].cell.y - w[0].cell.y).abs();
            assert_eq!(d, 1, "{:?}", w);
            assert!(w[1].t_enter_m >= w[0].t_enter_m);
        }
        assert_eq!(v.last().unwrap().cell, g.cell_of(WorldPoint::new(0.87, 1.14)));
        assert_eq!(v[0].cell, g.cell_of(WorldPoint::new(-1.93, -1.71)));
    }

    /// Entry distances in metres on a 5 cm grid, along a 3-4-5 segment: each crossing's distance
    /// from `from` is that of the grid line it crosses, worked out by hand (x lines every 0.05 m
    /// of x are 0.05 / 0.6 of the way, y lines 0.05 / 0.8, the segment 1 m long).
    #[test]
    fn entry_distances_are_metres_along_the_segment_on_a_fine_grid() {
        let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 40, 40);
        // From (0.01, 0.01) to (0.61, 0.81): 0.6 m in x, 0.8 m in y, 1.0 m long.
        let v = cells(&g, (0.01, 0.01), (0.61, 0.81));
        let mut expected: Vec<f64> = (1..=12)
            .map(|k| (0.05 * k as f64 - 0.01) / 0.6)
            .chain((1..=16).map(|k| (0.05 * k as f64 - 0.01) / 0.8))
            .collect();
        expected.sort_by(f64::total_cmp);
        assert_eq!(v.len(), expected.len() + 1, "the start cell and one cell per line crossed");
        assert_eq!(v[0].t_enter_m, 0.0);
        for (c, want) in v[1..].iter().zip(&expected) {
            assert!((c.t_enter_m - want).abs() < 1e-9, "{c:?}: entered at {want} m");
        }
    }

    #[test]
    fn negative_direction_and_break() {
        let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 10, 10);
        let mut seen = Vec::new();
        traverse_segment(&g, WorldPoint::new(5.5, 5.5), WorldPoint::new(0.5, 5.5), |c| {
            seen.push(c.cell.x);
            if c.cell.x == 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        });
        assert_eq!(seen, vec![5, 4, 3]);
    }

    #[test]
    fn nan_input_visits_nothing() {
        let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 10, 10);
        assert!(cells(&g, (f64::NAN, 0.0), (1.0, 1.0)).is_empty());
    }
}
