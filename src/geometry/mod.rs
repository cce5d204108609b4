//! Points and poses in the map (world) frame. The frames themselves are stated once, in
//! [`crate::grid`].

mod point;
mod pose;

pub use point::WorldPoint;
pub use pose::{Pose2, normalize_angle_rad};
