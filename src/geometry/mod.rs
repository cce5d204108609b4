//! Points and poses in the map (world) frame, and the laser scanner whose beams leave a pose. The
//! frames themselves are stated once, in [`crate::grid`].

mod laser;
mod point;
mod pose;

pub use laser::LaserConfig;
pub use point::WorldPoint;
pub use pose::{Pose2, normalize_angle_rad};
