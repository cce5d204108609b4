//! The rigid motion of the plane that best maps the estimated positions onto the true ones, and
//! the absolute trajectory error left after it: the ATE of the TUM RGB-D benchmark (Sturm et al.,
//! IROS 2012), which aligns by Horn's closed-form least-squares method (here in two dimensions
//! and without scale, as Umeyama 1991 gives it).
//!
//! The map frame starts equal to the world frame, so the project's headline ATE takes no
//! alignment. The aligned figure tells the two parts of that error apart: a heading the estimate
//! got wrong before it had anything to register against (a start farther from every wall than
//! the laser's range, where only the odometry measures the first turns) rotates the whole map,
//! which costs metres of unaligned ATE on a 100 m building and nothing here; a map bent or
//! stretched along the way costs both.

use super::TrajectoryRow;
use crate::geometry::WorldPoint;

/// The best alignment of a trajectory's estimate onto its truth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryAlignment {
    /// The rotation (radians, counter-clockwise) of the estimate about its centroid ...
    pub rotation_rad: f64,
    /// ... followed by the translation that puts that centroid on the truth's (metres).
    pub translation_m: [f64; 2],
    /// RMS distance of the aligned estimate from the true positions (metres).
    pub aligned_rmse_m: f64,
}

impl TrajectoryAlignment {
    /// A point of the estimate's (map) frame in the world frame: `R p + t`.
    pub fn map_to_world(&self, p: WorldPoint) -> WorldPoint {
        let (s, c) = self.rotation_rad.sin_cos();
        WorldPoint::new(
            c * p.x_m - s * p.y_m + self.translation_m[0],
            s * p.x_m + c * p.y_m + self.translation_m[1],
        )
    }

    /// A world point in the estimate's (map) frame: the inverse of the alignment,
    /// `Rᵀ (p − t)`.
    pub fn world_to_map(&self, p: WorldPoint) -> WorldPoint {
        let (s, c) = self.rotation_rad.sin_cos();
        let (dx, dy) = (p.x_m - self.translation_m[0], p.y_m - self.translation_m[1]);
        WorldPoint::new(c * dx + s * dy, -s * dx + c * dy)
    }
}

/// The least-squares rigid alignment of `pose_in_map` onto `true_pose_in_world` over every row
/// (`None` without rows). Sums run in row order, so every host gets the same figures.
pub fn align_trajectory(rows: &[TrajectoryRow]) -> Option<TrajectoryAlignment> {
    if rows.is_empty() {
        return None;
    }
    let n = rows.len() as f64;
    let centroid = |point: fn(&TrajectoryRow) -> WorldPoint| {
        let (sx, sy) = rows.iter().map(point).fold((0.0, 0.0), |(sx, sy), p| (sx + p.x_m, sy + p.y_m));
        WorldPoint::new(sx / n, sy / n)
    };
    let est = centroid(|r| r.pose_in_map.position());
    let truth = centroid(|r| r.true_pose_in_world.position());
    // The rotation that maximises Σ bᵢ · R aᵢ: atan2(Σ aᵢ × bᵢ, Σ aᵢ · bᵢ).
    let (mut dot, mut cross) = (0.0f64, 0.0f64);
    for r in rows {
        let (a, b) = (r.pose_in_map.position(), r.true_pose_in_world.position());
        let (ax, ay, bx, by) = (a.x_m - est.x_m, a.y_m - est.y_m, b.x_m - truth.x_m, b.y_m - truth.y_m);
        dot += ax * bx + ay * by;
        cross += ax * by - ay * bx;
    }
    let rotation_rad = cross.atan2(dot);
    let (s, c) = rotation_rad.sin_cos();
    let mut sq = 0.0f64;
    for r in rows {
        let (a, b) = (r.pose_in_map.position(), r.true_pose_in_world.position());
        let (ax, ay) = (a.x_m - est.x_m, a.y_m - est.y_m);
        let (x, y) = (truth.x_m + c * ax - s * ay, truth.y_m + s * ax + c * ay);
        sq += (x - b.x_m).powi(2) + (y - b.y_m).powi(2);
    }
    let translation_m = [truth.x_m - (c * est.x_m - s * est.y_m), truth.y_m - (s * est.x_m + c * est.y_m)];
    Some(TrajectoryAlignment { rotation_rad, translation_m, aligned_rmse_m: (sq / n).sqrt() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;

    fn row(tick: u64, truth: Pose2, est: Pose2) -> TrajectoryRow {
        TrajectoryRow { tick, true_pose_in_world: truth, pose_in_map: est }
    }

    /// An L-shaped true path, 60 m down and 40 m across.
    fn truth_path() -> Vec<Pose2> {
        (0..=60)
            .map(|i| Pose2::new(10.0, 100.0 - f64::from(i), 0.0))
            .chain((1..=40).map(|i| Pose2::new(10.0 + f64::from(i), 40.0, 0.0)))
            .collect()
    }

    #[test]
    fn a_rotated_and_shifted_copy_aligns_to_nothing_and_names_its_rotation() {
        let rot = (-0.7f64).to_radians();
        let (s, c) = rot.sin_cos();
        let rows: Vec<_> = truth_path()
            .into_iter()
            .enumerate()
            .map(|(i, t)| {
                // The estimate: the truth rotated by -0.7° about the start and moved 0.3 m.
                let (dx, dy) = (t.x_m - 10.0, t.y_m - 100.0);
                let est = Pose2::new(
                    10.0 + c * dx - s * dy + 0.3,
                    100.0 + s * dx + c * dy - 0.1,
                    t.theta_rad + rot,
                );
                row(i as u64, t, est)
            })
            .collect();
        let unaligned = crate::runtime::TrajectoryError::of(&rows).rmse_m;
        let a = align_trajectory(&rows).unwrap();
        assert!(unaligned > 0.3, "the rotation costs decimetres unaligned: {unaligned}");
        assert!(a.aligned_rmse_m < 1e-9, "{a:?}");
        assert!((a.rotation_rad.to_degrees() - 0.7).abs() < 1e-9, "{a:?}");
        // The alignment maps each estimate onto its truth.
        let (s, c) = a.rotation_rad.sin_cos();
        for r in &rows {
            let p = r.pose_in_map.position();
            let x = c * p.x_m - s * p.y_m + a.translation_m[0];
            let y = s * p.x_m + c * p.y_m + a.translation_m[1];
            assert!(
                (x - r.true_pose_in_world.x_m).abs() < 1e-9 && (y - r.true_pose_in_world.y_m).abs() < 1e-9
            );
            let there = a.map_to_world(p);
            assert!((there.x_m - x).abs() < 1e-12 && (there.y_m - y).abs() < 1e-12);
            let back = a.world_to_map(r.true_pose_in_world.position());
            assert!((back.x_m - p.x_m).abs() < 1e-9 && (back.y_m - p.y_m).abs() < 1e-9);
        }
    }

    #[test]
    fn a_stretched_estimate_keeps_its_error_and_no_rows_give_none() {
        // 2 % longer along the first leg: no rigid motion undoes a stretch.
        let rows: Vec<_> = truth_path()
            .into_iter()
            .enumerate()
            .map(|(i, t)| row(i as u64, t, Pose2::new(t.x_m, 100.0 - (100.0 - t.y_m) * 1.02, 0.0)))
            .collect();
        let a = align_trajectory(&rows).unwrap();
        assert!(a.aligned_rmse_m > 0.2, "{a:?}");
        assert!(a.aligned_rmse_m <= crate::runtime::TrajectoryError::of(&rows).rmse_m);
        assert_eq!(align_trajectory(&[]), None);
        // A robot that never moved: nothing to rotate.
        let still = vec![row(0, Pose2::new(1.0, 2.0, 0.0), Pose2::new(1.0, 2.0, 0.0)); 3];
        assert_eq!(align_trajectory(&still).unwrap().aligned_rmse_m, 0.0);
    }
}
