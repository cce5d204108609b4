//! What the SLAM counted over a trial: [`SlamStats`], with its registration failures by reason
//! ([`FailureCounts`]) and registration times ([`DurationSummary`]).

use super::{FirstRegistration, HeadingReferenceStats, LoopClosureStats, OdometryCorrection};
use crate::geometry::Pose2;
use crate::message::Tick;
use serde::{Deserialize, Serialize};

/// Durations, a reporting figure only (never fed back into the trial): nearest-rank median and
/// 99th percentile ([`crate::percentile`]) and the maximum.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DurationSummary {
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl DurationSummary {
    pub fn of(samples_ms: &[f64]) -> Self {
        if samples_ms.is_empty() {
            return Self::default();
        }
        let mut v = samples_ms.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |p: f64| crate::percentile::nearest_rank(&v, p);
        Self { median_ms: at(0.5), p99_ms: at(0.99), max_ms: v[v.len() - 1] }
    }
}

/// Registration failures by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FailureCounts {
    pub too_few_correspondences: u64,
    pub residual_too_large: u64,
    pub correction_too_large: u64,
    pub not_converged: u64,
    #[serde(default)]
    pub odometry_disagreement: u64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SlamStats {
    /// Scans registered against the map (the first scan of a trial starts the map instead).
    pub registrations: u64,
    /// Registrations that failed the quality test; their ticks fell back to odometry.
    pub registration_failures: u64,
    pub failures: FailureCounts,
    /// Scans skipped whole: a beam count other than the configured one, a header with a
    /// non-finite angle or range maximum, no valid return, or a non-finite odometry pose.
    pub skipped_scans: u64,
    /// Readings skipped: NaN, `-inf`, negative, or finite beyond the range maximum.
    pub invalid_readings: u64,
    /// Skipped scans without a single return but with `+inf` beams: inserted into the grid at
    /// the odometry prediction as free space (see [`super::Registration::NoReturns`]).
    #[serde(default)]
    pub no_return_scans: u64,
    /// Scans with too few correspondences that saw mostly unmapped ground, mapped at the
    /// odometry prediction (see [`super::NOVEL_SCAN_MAX_OVERLAP`]).
    #[serde(default)]
    pub novel_scans: u64,
    /// Registrations accepted although they disagreed with the odometry prediction, because the
    /// scans kept finding the same correction of it (see [`super::RELOCALIZE_STREAK`]).
    #[serde(default)]
    pub relocalizations: u64,
    /// The longest stretch of travel (by odometry) without a registration that passed the quality
    /// test: the estimate dead-reckoned there (a hall wider than the laser's range, a view of
    /// unmapped ground, refused scans), so the trajectory error grows as the odometry's.
    #[serde(default)]
    pub longest_dead_reckoning_m: f64,
    /// The scan that anchored the map and the odometry before it (`None`: none did): a heading
    /// error of the order of its `heading_sigma_deg` is in the map for good.
    #[serde(default)]
    pub first_registration: Option<FirstRegistration>,
    pub map_points: u64,
    /// Accepted registrations whose scan left a translation direction unconstrained (information
    /// per inlier below `degenerate_information`, as along a corridor): that direction followed
    /// the odometry prior.
    #[serde(default)]
    pub degenerate_registrations: u64,
    /// The odometry's systematic error as learnt by the end (see [`super::OdometryCalibration`]).
    #[serde(default)]
    pub odometry_correction: OdometryCorrection,
    pub icp_iterations: u64,
    pub registration_time_ms: DurationSummary,
    /// The back end: keyframes, loop closures proposed, accepted and rejected, optimisations.
    #[serde(default)]
    pub loop_closure: LoopClosureStats,
    /// Every inserted scan's tick and final (optimised) pose, for the optimised trajectory.
    #[serde(default)]
    pub optimized_trajectory: Vec<(Tick, Pose2)>,
    /// The building's reference direction and the registrations it took part in.
    #[serde(default)]
    pub heading_reference: HeadingReferenceStats,
}
