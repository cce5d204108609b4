//! Measuring a trial against the ground truth: coverage of the reachable free space, and the
//! fingerprint of the true trajectory.

mod coverage;
mod trajectory;

pub use coverage::{CoverageReference, widest_free_pose};
pub use trajectory::{TrajectoryRecorder, TrajectoryRow};
