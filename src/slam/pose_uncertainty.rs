//! The covariance of the pose estimate relative to the map, carried from tick to tick: grown by
//! each odometry increment's noise, shrunk by each registration's information (an extended
//! Kalman filter on the pose whose measurement update is the ICP solve with a prior).

use super::{OdometryModel, SlamConfig};
use crate::geometry::Pose2;
use nalgebra::{Matrix3, Vector3};

/// The pose covariance (x, y in metres, θ in radians, map frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseUncertainty {
    covariance: Matrix3<f64>,
}

impl PoseUncertainty {
    /// The uncertainty at the start of a trial: the floor (the map frame is defined by the first
    /// pose, so only the map's own resolution limits it).
    pub fn at_floor(config: &SlamConfig) -> Self {
        Self { covariance: floor(config) }
    }

    /// No uncertainty at all (the start pose as such, without the floor).
    pub fn exact() -> Self {
        Self { covariance: Matrix3::zeros() }
    }

    pub fn covariance(&self) -> Matrix3<f64> {
        self.covariance
    }

    /// The information (inverse covariance) of the pose, `None` if the covariance is singular.
    pub fn information(&self) -> Option<Matrix3<f64>> {
        self.covariance.try_inverse().filter(|m| m.iter().all(|v| v.is_finite()))
    }

    /// Propagates the covariance through `pose ∘ increment` (first-order), adding the noise of
    /// `increment` under `model`.
    pub fn predict(&self, pose: Pose2, increment: Pose2, model: &OdometryModel) -> Self {
        let (s, c) = pose.theta_rad.sin_cos();
        let (dx, dy) = (increment.x_m, increment.y_m);
        let f = Matrix3::new(1.0, 0.0, -s * dx - c * dy, 0.0, 1.0, c * dx - s * dy, 0.0, 0.0, 1.0);
        let distance_m = dx.hypot(dy);
        let sigma_t = model.translation_sigma_frac * distance_m;
        let sigma_r = (model.rotation_sigma_frac * increment.theta_rad)
            .hypot(model.rotation_sigma_rad_per_m * distance_m);
        // Translation noise along the direction of travel (robot frame), rotated into the map.
        let (ux, uy) = if distance_m > 0.0 { (dx / distance_m, dy / distance_m) } else { (1.0, 0.0) };
        let along = Vector3::new(c * ux - s * uy, s * ux + c * uy, 0.0);
        let q = along * along.transpose() * (sigma_t * sigma_t)
            + Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, sigma_r * sigma_r));
        Self { covariance: f * self.covariance * f.transpose() + q }
    }

    /// The posterior after a registration whose total information (scan plus prior) is
    /// `information`, kept at or above the floor on the diagonal.
    pub fn update(&self, information: &Matrix3<f64>, config: &SlamConfig) -> Self {
        let Some(posterior) = information.try_inverse().filter(|m| m.iter().all(|v| v.is_finite())) else {
            return *self;
        };
        let mut covariance = (posterior + posterior.transpose()) * 0.5;
        let f = floor(config);
        for i in 0..3 {
            let lift = f[(i, i)] - covariance[(i, i)];
            if lift > 0.0 {
                covariance[(i, i)] += lift;
            }
        }
        Self { covariance }
    }

    /// The squared Mahalanobis distance of `pose` from `reference` under this covariance.
    pub fn mahalanobis_sq(&self, pose: Pose2, reference: Pose2) -> f64 {
        let d = Vector3::new(
            pose.x_m - reference.x_m,
            pose.y_m - reference.y_m,
            crate::geometry::normalize_angle_rad(pose.theta_rad - reference.theta_rad),
        );
        match self.information() {
            Some(info) => (d.transpose() * info * d)[(0, 0)],
            None => f64::INFINITY,
        }
    }
}

fn floor(config: &SlamConfig) -> Matrix3<f64> {
    let t = config.pose_sigma_floor_m * config.pose_sigma_floor_m;
    let r = config.pose_sigma_floor_rad * config.pose_sigma_floor_rad;
    Matrix3::from_diagonal(&Vector3::new(t, t, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driving_grows_the_uncertainty() {
        let config = SlamConfig::default();
        let mut u = PoseUncertainty::at_floor(&config);
        let pose = Pose2::new(0.0, 0.0, 0.0);
        for _ in 0..100 {
            u = u.predict(pose, Pose2::new(0.05, 0.0, 0.0), &config.odometry_model);
        }
        let p = u.covariance();
        // 100 increments of 5 cm at 2.24 % σ: σ² grows by 100 · (1.12 mm)² = 1.25e-4 m² from
        // the floor's.
        let floor_m2 = config.pose_sigma_floor_m.powi(2);
        assert!((p[(0, 0)] - floor_m2 - 1.25e-4).abs() < 1e-6, "{p}");
        // Heading noise per metre grows the heading variance, and through it the lateral one:
        // 100 · (5 cm · 1.8 % per m)² = 8.1e-5 rad² from the floor's.
        let floor_rad2 = config.pose_sigma_floor_rad.powi(2);
        assert!((p[(2, 2)] - floor_rad2 - 8.09e-5).abs() < 1e-6, "{p}");
        assert!(p[(1, 1)] > 1e-3, "heading uncertainty becomes lateral uncertainty: {p}");
        let standing = u.predict(pose, Pose2::new(0.0, 0.0, 0.0), &config.odometry_model);
        assert_eq!(standing.covariance(), p, "standing still adds nothing");
    }

    #[test]
    fn updates_keep_the_floor() {
        let config = SlamConfig::default();
        let u = PoseUncertainty::at_floor(&config);
        let strong = Matrix3::from_diagonal(&Vector3::new(1e9, 1e9, 1e9));
        assert_eq!(u.update(&strong, &config).covariance(), u.covariance());
        let singular = Matrix3::zeros();
        assert_eq!(u.update(&singular, &config), u, "a singular information changes nothing");
    }
}
