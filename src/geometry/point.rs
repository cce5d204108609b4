//! [`WorldPoint`]: a point in the world (map) frame, in metres.

use serde::{Deserialize, Serialize};

/// A point in the world (map) frame, in metres. Distinct from [`crate::grid::CellIndex`] on purpose:
/// converting between the two always goes through a [`crate::grid::GridGeometry`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WorldPoint {
    pub x_m: f64,
    pub y_m: f64,
}

impl WorldPoint {
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    pub fn distance_m(self, other: WorldPoint) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }

    pub fn is_finite(self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite()
    }
}
