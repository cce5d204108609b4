//! [`Pose2`]: a planar pose in metres and radians, with composition (`⊕`), the motion between two poses and
//! point transforms; [`normalize_angle_rad`] wraps angles to `(-pi, pi]`.

use super::WorldPoint;
use nalgebra::{Isometry2, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A planar pose: position in metres and heading in radians (counter-clockwise from +x), in the
/// frame named by the field that holds it (`pose_in_map`, `true_pose_in_world`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

/// Wraps an angle to `(-pi, pi]`.
#[inline]
pub fn normalize_angle_rad(angle_rad: f64) -> f64 {
    // The remainder of an angle already within one turn is the angle itself (IEEE 754's fmod
    // is exact), so the library call is only made for the others.
    let mut a = if angle_rad.abs() < 2.0 * PI { angle_rad } else { angle_rad % (2.0 * PI) };
    if a <= -PI {
        a += 2.0 * PI;
    } else if a > PI {
        a -= 2.0 * PI;
    }
    a
}

impl Pose2 {
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self { x_m, y_m, theta_rad }
    }

    pub fn position(self) -> WorldPoint {
        WorldPoint::new(self.x_m, self.y_m)
    }

    pub fn is_finite(self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite()
    }

    pub fn to_isometry(self) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(self.x_m, self.y_m), self.theta_rad)
    }

    pub fn from_isometry(iso: &Isometry2<f64>) -> Self {
        Self::new(iso.translation.x, iso.translation.y, iso.rotation.angle())
    }

    /// `self ⊕ delta`: applies a motion expressed in this pose's own frame.
    pub fn compose(self, delta: Pose2) -> Pose2 {
        let (s, c) = self.theta_rad.sin_cos();
        Pose2::new(
            self.x_m + c * delta.x_m - s * delta.y_m,
            self.y_m + s * delta.x_m + c * delta.y_m,
            normalize_angle_rad(self.theta_rad + delta.theta_rad),
        )
    }

    /// `self⁻¹ ⊕ other`: the motion from this pose to `other`, in this pose's frame.
    pub fn between(self, other: Pose2) -> Pose2 {
        let (s, c) = self.theta_rad.sin_cos();
        let dx = other.x_m - self.x_m;
        let dy = other.y_m - self.y_m;
        Pose2::new(c * dx + s * dy, -s * dx + c * dy, normalize_angle_rad(other.theta_rad - self.theta_rad))
    }

    /// Transforms a point given in this pose's frame into the parent frame.
    pub fn transform_point(self, local: WorldPoint) -> WorldPoint {
        let (s, c) = self.theta_rad.sin_cos();
        WorldPoint::new(self.x_m + c * local.x_m - s * local.y_m, self.y_m + s * local.x_m + c * local.y_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_between_are_inverse() {
        let a = Pose2::new(1.0, -2.0, 0.7);
        let d = Pose2::new(0.3, 0.1, -0.2);
        let b = a.compose(d);
        let back = a.between(b);
        assert!((back.x_m - d.x_m).abs() < 1e-12);
        assert!((back.y_m - d.y_m).abs() < 1e-12);
        assert!((back.theta_rad - d.theta_rad).abs() < 1e-12);
        let iso = a.to_isometry() * d.to_isometry();
        let c = Pose2::from_isometry(&iso);
        assert!((c.x_m - b.x_m).abs() < 1e-12 && (c.theta_rad - b.theta_rad).abs() < 1e-12);
    }

    #[test]
    fn the_in_range_shortcut_is_the_remainder() {
        let turn = 2.0 * PI;
        let below = f64::from_bits(turn.to_bits() - 1);
        let above = f64::from_bits(turn.to_bits() + 1);
        for a in
            [0.0, -0.0, 1e-300, 1.0, -1.0, PI, -PI, 4.0, -4.0, 6.0, -6.0, below, -below, turn, -turn, above]
                .into_iter()
                .chain([-above, 7.0, -7.0, 1e6, -1e6, f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
        {
            let reference = {
                let mut r = a % turn;
                if r <= -PI {
                    r += turn;
                } else if r > PI {
                    r -= turn;
                }
                r
            };
            assert_eq!(normalize_angle_rad(a).to_bits(), reference.to_bits(), "{a}");
        }
    }

    #[test]
    fn angles_wrap() {
        assert!((normalize_angle_rad(3.0 * PI) - PI).abs() < 1e-12);
        assert!((normalize_angle_rad(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
    }
}
