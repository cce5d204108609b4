//! [`GridGeometry`]: where a grid lies in its frame (origin, cell size, size in cells) and the conversions
//! between world points, cells and flat indices; the conventions are in [`crate::grid`].

use super::CellIndex;
use crate::geometry::WorldPoint;
use serde::{Deserialize, Serialize};

/// Where a grid lies in its frame: the world position of the lower-left corner of cell `(0, 0)`,
/// the square cell size, and the size in cells. See the module docs for the conventions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridGeometry {
    pub origin: WorldPoint,
    pub resolution_m: f64,
    pub width: u32,
    pub height: u32,
}

impl GridGeometry {
    pub fn new(origin: WorldPoint, resolution_m: f64, width: u32, height: u32) -> Self {
        Self { origin, resolution_m, width, height }
    }

    /// The smallest grid of `resolution_m` cells that covers the rectangle `[min, max]`.
    pub fn covering(min: WorldPoint, max: WorldPoint, resolution_m: f64) -> Self {
        let width = ((max.x_m - min.x_m) / resolution_m).ceil().max(1.0) as u32;
        let height = ((max.y_m - min.y_m) / resolution_m).ceil().max(1.0) as u32;
        Self::new(min, resolution_m, width, height)
    }

    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The upper-right corner of the last cell.
    pub fn max_corner(&self) -> WorldPoint {
        WorldPoint::new(
            self.origin.x_m + self.width as f64 * self.resolution_m,
            self.origin.y_m + self.height as f64 * self.resolution_m,
        )
    }

    /// The cell that contains `point` (possibly outside the grid).
    pub fn cell_of(&self, point: WorldPoint) -> CellIndex {
        CellIndex::new(
            ((point.x_m - self.origin.x_m) / self.resolution_m).floor() as i32,
            ((point.y_m - self.origin.y_m) / self.resolution_m).floor() as i32,
        )
    }

    pub fn center_of(&self, cell: CellIndex) -> WorldPoint {
        WorldPoint::new(
            self.origin.x_m + (cell.x as f64 + 0.5) * self.resolution_m,
            self.origin.y_m + (cell.y as f64 + 0.5) * self.resolution_m,
        )
    }

    pub fn contains(&self, cell: CellIndex) -> bool {
        cell.x >= 0 && cell.y >= 0 && (cell.x as u32) < self.width && (cell.y as u32) < self.height
    }

    /// `y · width + x`, or `None` outside the grid.
    pub fn flat_index(&self, cell: CellIndex) -> Option<usize> {
        self.contains(cell).then(|| cell.y as usize * self.width as usize + cell.x as usize)
    }

    pub fn cell_at(&self, flat: usize) -> CellIndex {
        let w = self.width as usize;
        CellIndex::new((flat % w) as i32, (flat / w) as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_and_point_round_trip() {
        let g = GridGeometry::new(WorldPoint::new(-1.0, 2.0), 0.05, 40, 20);
        let c = g.cell_of(WorldPoint::new(-0.974, 2.051));
        assert_eq!(c, CellIndex::new(0, 1));
        let p = g.center_of(CellIndex::new(3, 4));
        assert!((p.x_m - (-1.0 + 0.175)).abs() < 1e-12 && (p.y_m - (2.0 + 0.225)).abs() < 1e-12);
        assert_eq!(g.cell_of(p), CellIndex::new(3, 4));
        assert_eq!(g.flat_index(CellIndex::new(3, 4)), Some(4 * 40 + 3));
        assert_eq!(g.cell_at(4 * 40 + 3), CellIndex::new(3, 4));
        assert_eq!(g.flat_index(CellIndex::new(40, 0)), None);
        assert_eq!(g.flat_index(CellIndex::new(-1, 0)), None);
    }
}
