//! [`CellIndex`]: integer cell coordinates on a grid, and [`NEIGHBOURS_8`], the 8-neighbourhood in the
//! order every grid kernel uses.

use serde::{Deserialize, Serialize};

/// Integer cell coordinates on a [`super::GridGeometry`]: column `x`, row `y` (row 0 at the bottom).
/// May lie outside the grid; [`super::GridGeometry::flat_index`] says whether it is inside.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CellIndex {
    pub x: i32,
    pub y: i32,
}

impl CellIndex {
    pub const fn new(x: i32, y: i32) -> Self {
        Self { x, y }
    }

    pub const fn offset(self, dx: i32, dy: i32) -> Self {
        Self::new(self.x + dx, self.y + dy)
    }
}

/// The 8-neighbourhood as `(dx, dy)`, in the order used by every grid kernel (predecessor codes in
/// [`super::ReachabilityMap`] index into this table): the four axis neighbours first, then the
/// four diagonals.
pub const NEIGHBOURS_8: [(i32, i32); 8] =
    [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];
