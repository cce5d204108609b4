//! [`TrialResult`]: everything a trial produced, its [`TrialSummary`] (`summary.json`) with the coverage
//! curve's [`CoverageSample`]s and each node's [`NodeTiming`], and the estimate's [`TrajectoryError`].

use crate::config::TrialConfig;
use crate::evaluation::{RelativePoseError, TrajectoryRow};
use crate::geometry::Pose2;
use crate::geometry::normalize_angle_rad;
use crate::grid::ReflectionGrid;
use crate::message::{Goal, Termination};
use crate::nodes::LocalizationMode;
use crate::slam::{DurationSummary, FailureCounts};
use serde::{Deserialize, Serialize};

/// Wall time spent in one node's step over a trial (runtime bookkeeping, never fed back).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct NodeTiming {
    pub total_ms: f64,
    pub mean_per_tick_ms: f64,
    pub max_ms: f64,
    /// The explorer's steps in which it planned (median, p99, max): what a plan costs on the
    /// chain's critical path. In-process runs only; the deployed explorer reports its totals.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan_ms: Option<DurationSummary>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialSummary {
    pub world: String,
    pub strategy: String,
    /// `truth` or `slam`.
    pub localization: LocalizationMode,
    pub seed: u64,
    pub start: Pose2,
    pub path_length_m: f64,
    pub coverage: f64,
    /// `coverage` of the final map taken into the world frame by the trajectory's best rigid
    /// alignment (see `ate_aligned_rmse_m`): a map that is complete but turned as a whole by
    /// `ate_alignment_deg` loses coverage against the world's cells near its far walls, and
    /// not here.
    #[serde(default)]
    pub coverage_aligned: f64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub ticks: u64,
    pub goals: u32,
    pub plans: u64,
    pub termination: Termination,
    /// Why the trial ended, in words (for `stuck`: the attempts and where).
    pub termination_detail: String,
    pub trajectory_sha256: String,
    /// SHA-256 over every tick's pose estimate, map update, explorer status, goal and path, and
    /// the drive's commands ([`super::RunDigest`]): what `explore replay` recomputes and checks.
    /// Empty in results written before it existed.
    #[serde(default)]
    pub run_digest: String,
    pub blocked_moves: u64,
    /// Times the robot made no progress on its path for 5 s and the explorer planned around.
    pub stuck_events: u64,
    /// Absolute trajectory error of the estimate against the true pose, over every tick. The map
    /// frame starts equal to the world frame, so no alignment is applied (a stricter figure than
    /// the aligned ATE of the TUM tools).
    pub ate_rmse_m: f64,
    pub ate_max_m: f64,
    pub ate_rmse_deg: f64,
    /// The ATE after the least-squares rigid alignment of the estimate onto the truth (the TUM
    /// tools' ATE; [`crate::evaluation::align_trajectory`]): what is left once a heading error the
    /// whole map shares (typically from turns at a start with nothing in the laser's range) is
    /// taken out.
    #[serde(default)]
    pub ate_aligned_rmse_m: f64,
    /// The rotation of that alignment (degrees): how far the whole estimate is turned from the
    /// world.
    #[serde(default)]
    pub ate_alignment_deg: f64,
    /// Relative pose error over travelled-distance windows of the true path
    /// ([`crate::evaluation::RPE_WINDOWS_M`]); a window longer than the path is left out.
    pub rpe: Vec<RelativePoseError>,
    /// Observed cells of the final map with a reflection probability above the explorer's
    /// `p_free` (observed obstacles).
    pub map_occupied_cells: u64,
    /// The fraction of `map_occupied_cells` whose centre lies farther than
    /// [`crate::evaluation::MAP_CONSISTENCY_TOLERANCE_M`] from every true obstacle of the world;
    /// `null` without occupied cells.
    pub map_inconsistent_fraction: Option<f64>,
    /// `map_inconsistent_fraction` of the final map taken into the world frame by the
    /// trajectory's best rigid alignment (see `ate_aligned_rmse_m`).
    #[serde(default)]
    pub map_inconsistent_fraction_aligned: Option<f64>,
    pub registration_failures: u64,
    pub registration_failure_reasons: FailureCounts,
    pub registrations: u64,
    pub icp_iterations_mean: f64,
    pub skipped_scans: u64,
    pub invalid_readings: u64,
    pub map_points: u64,
    /// Accepted registrations whose scan left a translation direction to the odometry prior.
    pub degenerate_registrations: u64,
    /// Registrations accepted although they disagreed with the odometry prediction, because
    /// consecutive scans kept finding the same correction of it ([`crate::slam::RELOCALIZE_STREAK`]).
    #[serde(default)]
    pub relocalizations: u64,
    /// The longest travel without a registered scan, where the estimate dead-reckoned on the
    /// odometry alone (a hall wider than the laser's range); 0 without SLAM.
    #[serde(default)]
    pub longest_dead_reckoning_m: f64,
    /// The scan that anchored the map (the first with enough returns, or the first registered in
    /// full), the odometry's travel and turn before it and its heading standard deviation then,
    /// which no later scan can reduce (a start in a hall wider than the laser's range; see
    /// [`crate::slam::FirstRegistration`]); `None` without SLAM or if nothing anchored it.
    #[serde(default)]
    pub first_registration: Option<crate::slam::FirstRegistration>,
    /// The odometry's systematic error the SLAM learnt (translation scale, heading drift per
    /// metre, turn scale error); no error without SLAM.
    #[serde(default)]
    pub odometry_correction: crate::slam::OdometryCorrection,
    /// The building's reference direction, if the first scans established one, and the
    /// registrations whose heading its walls took part in (see [`crate::slam::HeadingReference`]).
    #[serde(default)]
    pub heading_reference: crate::slam::HeadingReferenceStats,
    /// The SLAM back end: keyframes, loop closures proposed / accepted / rejected by reason,
    /// optimisations and their wall time, insertions rebased.
    pub loop_closure: crate::slam::LoopClosureStats,
    /// ATE of the back end's final (optimised) poses of every inserted scan; `None` without SLAM.
    /// `ate_rmse_m` is of the online estimate, the poses the explorer used.
    pub optimized_ate_rmse_m: Option<f64>,
    pub optimized_ate_max_m: Option<f64>,
    pub registration_time_ms: DurationSummary,
    /// Coverage against sim time and distance travelled, sampled every
    /// [`super::COVERAGE_SAMPLE_PERIOD_S`] and at the end.
    pub coverage_curve: Vec<CoverageSample>,
    /// T90 and T99: when the coverage first reached 90 % and 99 % of `coverage` (sim time and
    /// distance travelled, interpolated on `coverage_curve`; Explore-Bench's metrics, see
    /// [`crate::evaluation::coverage_milestones`]).
    pub coverage_milestones: Vec<crate::evaluation::CoverageMilestone>,
    pub timing_ms: std::collections::BTreeMap<String, NodeTiming>,
    pub config: TrialConfig,
}

/// Everything a trial produced.
pub struct TrialResult {
    pub summary: TrialSummary,
    pub trajectory: Vec<TrajectoryRow>,
    /// The SLAM back end's final pose of every inserted scan, by tick (empty without SLAM).
    pub optimized_trajectory: Vec<(u64, Pose2)>,
    pub goals: Vec<Goal>,
    pub final_map: ReflectionGrid,
}

/// One point of the coverage curve (in `summary.json` and in each line of `results.jsonl`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoverageSample {
    pub sim_time_s: f64,
    pub path_length_m: f64,
    pub coverage: f64,
}

/// Absolute trajectory error of `pose_in_map` against `true_pose_in_world`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryError {
    pub rmse_m: f64,
    pub max_m: f64,
    pub rmse_deg: f64,
}

impl TrajectoryError {
    pub fn of(rows: &[TrajectoryRow]) -> Self {
        if rows.is_empty() {
            return Self::default();
        }
        let (mut sq, mut max, mut sq_rad) = (0.0f64, 0.0f64, 0.0f64);
        for r in rows {
            let d = r.true_pose_in_world.position().distance_m(r.pose_in_map.position());
            let a = normalize_angle_rad(r.pose_in_map.theta_rad - r.true_pose_in_world.theta_rad);
            sq += d * d;
            max = max.max(d);
            sq_rad += a * a;
        }
        let n = rows.len() as f64;
        Self { rmse_m: (sq / n).sqrt(), max_m: max, rmse_deg: (sq_rad / n).sqrt().to_degrees() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// By hand: errors of 3-4-5 m, 0 m and a heading across ±π. RMSE over three rows:
    /// √((25 + 0 + 0) / 3) m; max 5 m; heading errors 0°, 0° and 2° (179° against −179°, not
    /// 358°): √(4 / 3)°.
    #[test]
    fn the_trajectory_error_is_the_hand_computed_rmse() {
        let row = |tick, truth: Pose2, estimate: Pose2| TrajectoryRow {
            tick,
            true_pose_in_world: truth,
            pose_in_map: estimate,
        };
        let deg = f64::to_radians;
        let rows = [
            row(0, Pose2::new(1.0, 1.0, 0.0), Pose2::new(4.0, 5.0, 0.0)),
            row(1, Pose2::new(2.0, 0.0, 0.5), Pose2::new(2.0, 0.0, 0.5)),
            row(2, Pose2::new(0.0, 0.0, deg(179.0)), Pose2::new(0.0, 0.0, deg(-179.0))),
        ];
        let e = TrajectoryError::of(&rows);
        assert!((e.rmse_m - (25.0f64 / 3.0).sqrt()).abs() < 1e-12, "{e:?}");
        assert_eq!(e.max_m, 5.0);
        assert!((e.rmse_deg - (4.0f64 / 3.0).sqrt()).abs() < 1e-9, "{e:?}");
        assert_eq!(TrajectoryError::of(&[]), TrajectoryError::default());
    }
}
