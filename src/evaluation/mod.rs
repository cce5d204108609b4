//! Measuring a trial against the ground truth: coverage of the reachable free space, the
//! fingerprint of the true trajectory, the relative pose error of the estimate, its error after
//! the best rigid alignment, the consistency of the map with the world and the time to 90 % and
//! 99 % of the final coverage.

mod coverage;
mod coverage_milestones;
mod map_consistency;
mod relative_pose_error;
mod trajectory;
mod trajectory_alignment;

pub use crate::world::widest_free_pose;
pub use coverage::CoverageReference;
pub use coverage_milestones::{
    COVERAGE_MILESTONE_FRACTIONS, CoverageMilestone, coverage_milestone, coverage_milestones,
};
pub use map_consistency::{MAP_CONSISTENCY_TOLERANCE_M, MapConsistency, map_consistency, map_consistency_in};
pub use relative_pose_error::{
    RPE_START_SPACING_M, RPE_WINDOWS_M, RelativePoseError, relative_pose_error, relative_pose_errors,
};
pub use trajectory::{TrajectoryRecorder, TrajectoryRow};
pub use trajectory_alignment::{TrajectoryAlignment, align_trajectory};
