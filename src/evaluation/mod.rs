//! Measuring a trial against the ground truth: coverage of the reachable free space, and the
//! fingerprint of the true trajectory.

mod coverage;
mod trajectory;

pub use crate::world::widest_free_pose;
pub use coverage::CoverageReference;
pub use trajectory::{TrajectoryRecorder, TrajectoryRow};
