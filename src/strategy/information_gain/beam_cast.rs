//! The traversal of one simulated beam (Holz et al. 2010, sec. 3.2): Amanatides & Woo's, with the
//! boundary-crossing parameters in fixed point and jumps over certain-free space.

use super::cell_class::{FREE, UNKNOWN};
use super::scan_simulator::{Uncertain, visit};
use crate::geometry::WorldPoint;
use crate::grid::{GridGeometry, traverse_segment};
use std::ops::ControlFlow;

/// A beam in a certain-free cell at distance `d` from anything else jumps ahead `d − 2` cells
/// along its major axis (every cell it passes then is certain-free, so nothing to count) when
/// `d` is at least this; below, single steps are cheaper than the jump's divisions.
const JUMP_MIN_DISTANCE: u8 = 8;

/// Fixed-point scale of the traversal's segment parameter (0 at the sensor, 1 at the range
/// maximum): integer steps are exact, so jumps over free space land exactly where single steps
/// would, and comparisons are one-cycle integer compares.
const T_ONE: f64 = (1u64 << 52) as f64;
/// Parameters beyond this (a crossing far beyond the segment's end) saturate.
const T_NEVER: u64 = 1 << 62;

/// A traversal parameter in fixed point.
#[inline]
fn fixed(t: f64) -> u64 {
    // t ≥ 0: adding ½ and truncating rounds to nearest (without a libm call).
    if t * T_ONE < T_NEVER as f64 { (t * T_ONE + 0.5) as u64 } else { T_NEVER }
}

/// Casts one simulated beam `origin → end` (the range-maximum point; `origin` inside the grid):
/// stamps the unknown cells it observes, counts what it adds to uncertain ones.
///
/// The traversal of `ReflectionGrid::integrate_beam` (Amanatides & Woo: from the origin's cell,
/// step into the neighbour across the next cell boundary the segment crosses, `x` first on a tie,
/// `|Δx| + |Δy|` steps in all) with the parameters of the boundary crossings in fixed point (2⁻⁵²,
/// the precision `f64` has near 1); stepping over padded indices, so the ring of `STOP` cells ends
/// a beam that leaves the grid, as does the first obstacle. Not inlined: on its own the loop keeps
/// every variable in a register.
#[inline(never)]
pub(super) fn cast_beam(
    geometry: &GridGeometry,
    code: &[u8],
    seen: &mut [u8],
    stamp: u8,
    uncertain: &mut Uncertain<'_>,
    origin: WorldPoint,
    end: WorldPoint,
) {
    let res = geometry.resolution_m;
    let gx0 = (origin.x_m - geometry.origin.x_m) / res;
    let gy0 = (origin.y_m - geometry.origin.y_m) / res;
    let gx1 = (end.x_m - geometry.origin.x_m) / res;
    let gy1 = (end.y_m - geometry.origin.y_m) / res;
    let pw = geometry.width as isize + 2;
    let (dx, dy) = (gx1 - gx0, gy1 - gy0);
    let (cx, cy) = (floor(gx0) as i64, floor(gy0) as i64);
    let (ex, ey) = (floor(gx1) as i64, floor(gy1) as i64);
    let (step_x, t_max_x, t_delta_x) = axis(gx0, dx);
    let (step_y, t_max_y, t_delta_y) = axis(gy0, dy);
    let (mut tx, dtx, mut ty, dty) = (fixed(t_max_x), fixed(t_delta_x), fixed(t_max_y), fixed(t_delta_y));
    let (step_x, stride_y) = (step_x as isize, step_y as isize * pw);
    let mut idx = (cy as isize + 1) * pw + cx as isize + 1;
    let mut remaining = (ex - cx).unsigned_abs() + (ey - cy).unsigned_abs();
    loop {
        let i = idx as usize;
        let b = code[i];
        if b == UNKNOWN {
            seen[i] = stamp;
        } else if b >= FREE {
            let d = b - (FREE - 1);
            if d >= JUMP_MIN_DISTANCE && remaining > 0 {
                let (nx, ny) = free_jump(d, tx, ty, dtx, dty);
                if nx + ny >= remaining {
                    return; // the rest of the beam is certain-free
                }
                remaining -= nx + ny;
                tx = tx.saturating_add(nx * dtx);
                ty = ty.saturating_add(ny * dty);
                idx += nx as isize * step_x + ny as isize * stride_y;
                continue;
            }
        } else if !visit(code, seen, stamp, uncertain, i) {
            return;
        }
        if remaining == 0 {
            return;
        }
        remaining -= 1;
        let go_x = tx <= ty;
        tx = if go_x { tx + dtx } else { tx };
        ty = if go_x { ty } else { ty + dty };
        idx += if go_x { step_x } else { stride_y };
    }
}

/// The crossings a beam in a certain-free cell at free distance `d` can take at once, `(x, y)`:
/// every point of the segment up to `d − 2` major-axis cells beyond its next crossing lies within
/// chessboard distance `d − 1` of the cell, so in certain-free cells; take every crossing before
/// that parameter (exact in fixed point: the same state single steps would reach). Kept out of
/// the beam loop, whose registers its divisions would otherwise disturb.
#[inline(never)]
fn free_jump(d: u8, tx: u64, ty: u64, dtx: u64, dty: u64) -> (u64, u64) {
    let target = tx.min(ty).saturating_add(u64::from(d - 2).saturating_mul(dtx.min(dty)));
    let nx = if tx < target { (target - tx).div_ceil(dtx) } else { 0 };
    let ny = if ty < target { (target - ty).div_ceil(dty) } else { 0 };
    (nx, ny)
}

/// [`cast_beam`] through the generic [`traverse_segment`], for a sensor outside the grid.
pub(super) fn cast_beam_generic(
    geometry: &GridGeometry,
    code: &[u8],
    seen: &mut [u8],
    stamp: u8,
    uncertain: &mut Uncertain<'_>,
    origin: WorldPoint,
    end: WorldPoint,
) {
    let pw = geometry.width as usize + 2;
    let mut entered = false;
    traverse_segment(geometry, origin, end, |crossing| {
        if geometry.flat_index(crossing.cell).is_none() {
            return if entered { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
        }
        entered = true;
        let padded = (crossing.cell.y as usize + 1) * pw + crossing.cell.x as usize + 1;
        if visit(code, seen, stamp, uncertain, padded) {
            ControlFlow::Continue(())
        } else {
            ControlFlow::Break(())
        }
    });
}

/// `f64::floor` for the values a traversal meets (finite, well inside the `i64` range), without
/// the libm call the baseline x86-64 target makes of it.
#[inline(always)]
pub(super) fn floor(v: f64) -> f64 {
    let t = v as i64 as f64;
    if t > v { t - 1.0 } else { t }
}

/// Step direction, parameter of the first boundary crossing and parameter per cell along one axis,
/// exactly as in [`ReflectionGrid::integrate_beam`](crate::grid::ReflectionGrid::integrate_beam).
#[inline]
fn axis(start: f64, delta: f64) -> (i64, f64, f64) {
    if delta > 0.0 {
        (1, (floor(start) + 1.0 - start) / delta, 1.0 / delta)
    } else if delta < 0.0 {
        (-1, (start - floor(start)) / -delta, -1.0 / delta)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}
