//! Relative pose error over travelled-distance windows: Kümmerle et al., "On measuring the
//! accuracy of SLAM algorithms" (Autonomous Robots 27(4), 2009), in the distance-window form of the
//! KITTI odometry benchmark (Geiger et al., CVPR 2012) and TUM RGB-D's `evaluate_rpe`.
//!
//! For a window of length `L`, every start tick `i` is paired with the first later tick `j` whose
//! cumulative true path length is at least `L` further. The error of the pair is the motion the
//! estimate made between `i` and `j` compared with the true motion, both in their own start
//! frame: `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)` with `Q` true, `P` estimated. A global offset between
//! the two trajectories (the same rigid transform on every estimate) cancels out.

use super::TrajectoryRow;
use crate::geometry::Pose2;
use serde::Serialize;

/// The window lengths of `summary.json`'s `rpe`, metres: a short window for local drift and a
/// longer one, in the spirit of KITTI's 100–800 m windows scaled to indoor trajectories of tens
/// of metres.
pub const RPE_WINDOWS_M: [f64; 2] = [1.0, 5.0];

/// Windows start at every tick whose cumulative true path length passes a multiple of this
/// (KITTI starts its windows every 10 frames; a distance step does not oversample standstill).
pub const RPE_START_SPACING_M: f64 = 0.1;

/// The relative pose error over one window length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RelativePoseError {
    pub window_m: f64,
    /// Start/end pairs the figures are over (at least 1).
    pub pairs: u64,
    /// RMSE of the translation error of the relative motion, metres.
    pub translation_rmse_m: f64,
    /// `translation_rmse_m` as a percentage of `window_m`.
    pub translation_rmse_pct: f64,
    /// RMSE of the rotation error of the relative motion, degrees.
    pub rotation_rmse_deg: f64,
}

/// The error of the estimate's motion from `i` to `j` against the true one: translation in metres
/// and rotation in radians (absolute values), or `None` if a pose is not finite.
fn pair_error(start: &TrajectoryRow, end: &TrajectoryRow) -> Option<(f64, f64)> {
    let truth = start.true_pose_in_world.between(end.true_pose_in_world);
    let estimate = start.pose_in_map.between(end.pose_in_map);
    let e: Pose2 = truth.between(estimate);
    e.is_finite().then(|| (e.x_m.hypot(e.y_m), e.theta_rad.abs()))
}

/// The RPE of `rows` (in tick order) over windows of `window_m` metres of true path, or `None` if
/// the window is not positive or no window fits in the trajectory (or no pair has finite poses).
pub fn relative_pose_error(rows: &[TrajectoryRow], window_m: f64) -> Option<RelativePoseError> {
    if !(window_m.is_finite() && window_m > 0.0) || rows.len() < 2 {
        return None;
    }
    let mut travelled_m = Vec::with_capacity(rows.len());
    let mut sum_m = 0.0;
    for (k, row) in rows.iter().enumerate() {
        if k > 0 {
            sum_m += rows[k - 1].true_pose_in_world.position().distance_m(row.true_pose_in_world.position());
        }
        travelled_m.push(sum_m);
    }
    let (mut pairs, mut sq_m, mut sq_rad) = (0u64, 0.0f64, 0.0f64);
    let mut end = 0usize;
    let mut last_step: Option<f64> = None;
    for start in 0..rows.len() {
        let step = (travelled_m[start] / RPE_START_SPACING_M).floor();
        if last_step.is_some_and(|s| step <= s) {
            continue;
        }
        last_step = Some(step);
        let target_m = travelled_m[start] + window_m;
        end = end.max(start + 1);
        while end < rows.len() && travelled_m[end] < target_m {
            end += 1;
        }
        if end >= rows.len() {
            break; // no later start fits either: the path length only grows
        }
        if let Some((t_m, r_rad)) = pair_error(&rows[start], &rows[end]) {
            pairs += 1;
            sq_m += t_m * t_m;
            sq_rad += r_rad * r_rad;
        }
    }
    if pairs == 0 {
        return None;
    }
    let translation_rmse_m = (sq_m / pairs as f64).sqrt();
    Some(RelativePoseError {
        window_m,
        pairs,
        translation_rmse_m,
        translation_rmse_pct: 100.0 * translation_rmse_m / window_m,
        rotation_rmse_deg: (sq_rad / pairs as f64).sqrt().to_degrees(),
    })
}

/// The RPE for each of `windows_m` that fits in the trajectory, in the given order.
pub fn relative_pose_errors(rows: &[TrajectoryRow], windows_m: &[f64]) -> Vec<RelativePoseError> {
    windows_m.iter().filter_map(|&w| relative_pose_error(rows, w)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line along +x with `n` ticks of `step_m`, then a quarter turn on the spot and
    /// another leg along +y, so that heading errors show.
    fn truth(n: usize, step_m: f64) -> Vec<Pose2> {
        let mut poses: Vec<Pose2> = (0..n).map(|k| Pose2::new(k as f64 * step_m, 0.0, 0.0)).collect();
        let corner = poses[n - 1];
        for k in 1..n {
            poses.push(Pose2::new(corner.x_m, k as f64 * step_m, std::f64::consts::FRAC_PI_2));
        }
        poses
    }

    fn rows(truth: &[Pose2], estimate: impl Fn(Pose2) -> Pose2) -> Vec<TrajectoryRow> {
        truth
            .iter()
            .enumerate()
            .map(|(k, &t)| TrajectoryRow { tick: k as u64, true_pose_in_world: t, pose_in_map: estimate(t) })
            .collect()
    }

    #[test]
    fn identical_trajectories_have_zero_error() {
        let r = rows(&truth(200, 0.05), |t| t);
        let all = relative_pose_errors(&r, &RPE_WINDOWS_M);
        assert_eq!(all.len(), 2);
        for e in all {
            assert!(e.pairs > 10, "{e:?}");
            assert!(e.translation_rmse_m < 1e-12 && e.rotation_rmse_deg < 1e-9, "{e:?}");
        }
    }

    #[test]
    fn a_one_percent_scale_error_on_a_line_is_one_percent() {
        let line: Vec<Pose2> = (0..400).map(|k| Pose2::new(k as f64 * 0.05, 0.0, 0.0)).collect();
        let r = rows(&line, |t| Pose2::new(1.01 * t.x_m, t.y_m, t.theta_rad));
        let e = relative_pose_error(&r, 1.0).unwrap();
        // Windows end at the first tick at least 1 m on, so the true motion is 1.00–1.05 m.
        assert!((e.translation_rmse_pct - 1.0).abs() < 0.06, "{e:?}");
        assert!(e.rotation_rmse_deg.abs() < 1e-9);
        // Starts every 0.1 m over 19.95 m of path, of which the last metre has no window end.
        assert!((180..=190).contains(&e.pairs), "{e:?}");
        let e5 = relative_pose_error(&r, 5.0).unwrap();
        assert!((e5.translation_rmse_pct - 1.0).abs() < 0.02, "{e5:?}");
    }

    #[test]
    fn a_global_offset_gives_zero_error() {
        let offset = Pose2::new(0.7, -0.4, 0.3);
        let r = rows(&truth(200, 0.05), |t| offset.compose(t));
        for e in relative_pose_errors(&r, &RPE_WINDOWS_M) {
            assert!(e.translation_rmse_m < 1e-9 && e.rotation_rmse_deg < 1e-7, "{e:?}");
        }
        // A heading offset about the origin alone, too.
        let r = rows(&truth(200, 0.05), |t| Pose2::new(0.0, 0.0, 1.0).compose(t));
        let e = relative_pose_error(&r, 1.0).unwrap();
        assert!(e.translation_rmse_m < 1e-9, "{e:?}");
    }

    #[test]
    fn a_heading_drift_shows_as_rotation_and_translation_error() {
        // The estimate turns 1 degree per metre more than the truth along the +x leg.
        let line: Vec<Pose2> = (0..200).map(|k| Pose2::new(k as f64 * 0.05, 0.0, 0.0)).collect();
        let r = rows(&line, |t| {
            let drift = t.x_m.to_radians();
            Pose2::new(t.x_m * drift.cos(), t.x_m * drift.sin(), drift)
        });
        let e = relative_pose_error(&r, 1.0).unwrap();
        assert!((e.rotation_rmse_deg - 1.0).abs() < 0.06, "{e:?}");
        assert!(e.translation_rmse_m > 0.01, "{e:?}");
    }

    #[test]
    fn too_short_or_standing_trajectories_have_none() {
        let short: Vec<Pose2> = (0..10).map(|k| Pose2::new(k as f64 * 0.05, 0.0, 0.0)).collect();
        let r = rows(&short, |t| t);
        assert_eq!(relative_pose_error(&r, 1.0), None);
        assert!(relative_pose_errors(&r, &RPE_WINDOWS_M).is_empty());
        let still = rows(&[Pose2::default(); 50], |t| t);
        assert_eq!(relative_pose_error(&still, 1.0), None);
        assert_eq!(relative_pose_error(&[], 1.0), None);
        assert_eq!(relative_pose_error(&rows(&truth(200, 0.05), |t| t), 0.0), None);
        assert_eq!(relative_pose_error(&rows(&truth(200, 0.05), |t| t), f64::NAN), None);
        // Non-finite estimates are left out, never NaN.
        let nan = rows(&truth(200, 0.05), |_| Pose2::new(f64::NAN, 0.0, 0.0));
        assert_eq!(relative_pose_error(&nan, 1.0), None);
    }
}
