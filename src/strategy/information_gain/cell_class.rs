//! The one-byte cell codes of the map a scan is simulated on (Holz et al. 2010, sec. 3.2): each
//! cell's class, or for a certain-free cell its chessboard distance to anything else.

use crate::grid::CellCounts;

// What a simulated beam does in a cell: one byte per cell of the prepared map. Below `FREE` a
// class; from `FREE` on a certain-free cell (p = 0: a miss leaves it at p = 0), holding its
// chessboard distance `d ≥ 1` to the nearest cell that is not certain-free as `FREE − 1 + d`.
/// Unknown: the first miss observes it (`ln 2`), further ones change nothing.
pub(super) const UNKNOWN: u8 = 0;
/// `0 < p ≤ 0.5`: every miss counts.
pub(super) const UNCERTAIN_FREE: u8 = 1;
/// `p = 1`, and the ring of cells around the grid: the beam stops, gaining nothing.
pub(super) const STOP: u8 = 2;
/// `0.5 < p < 1`: the beam stops with a hit that counts.
pub(super) const UNCERTAIN_OBSTACLE: u8 = 3;
/// The first certain-free code (distance 1).
pub(super) const FREE: u8 = 4;
/// The largest distance stored.
pub(super) const FREE_DISTANCE_MAX: u8 = u8::MAX - FREE + 1;

pub(super) fn class_of(c: CellCounts) -> u8 {
    match (c.hits, c.misses) {
        (0, 0) => UNKNOWN,
        (0, _) => FREE - 1 + FREE_DISTANCE_MAX,
        (_, 0) => STOP,
        (h, m) if h > m => UNCERTAIN_OBSTACLE,
        _ => UNCERTAIN_FREE,
    }
}

/// The chessboard distance held by a prepared cell byte (0 for cells that are not certain-free).
#[inline(always)]
pub(super) fn free_distance(b: u8) -> u8 {
    b.saturating_sub(FREE - 1)
}
