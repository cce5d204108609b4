//! Online calibration of the odometry's systematic error, from the registered motion.
//!
//! Wheel odometry errs systematically (a wheel diameter off by a fraction, a wheelbase that is
//! not the nominal one: Borenstein and Feng's UMBmark, 1996), and a systematic error is the worst
//! kind for an incremental scan matcher: each registration stops a little short of the scan's
//! optimum on the side of the prediction (the cost surface of noisy point-to-line matching is
//! rough at the noise's scale), so a prediction that errs the same way every tick leaks into the
//! estimate, and through the map into every later tick. Measured on the IPA office maps: with
//! the default 0.25 °/m heading bias and 1 cm range noise the map turned by about 0.5° within
//! the first 25 m, while either alone left it within 0.1°.
//!
//! The model, per tick increment `u` (robot frame, `|u|` its length) of the odometry:
//!
//! - translation: the true increment is `k · u` (a scale error);
//! - rotation: the true heading change is `u_θ + a · |u| + b · u_θ` (a drift per metre driven
//!   and a scale error of turns).
//!
//! `k`, `a` and `b` are least-squares estimates over windows of consecutive accepted
//! registrations, [`CALIBRATION_WINDOW_M`] of travel or [`CALIBRATION_WINDOW_RAD`] of turning
//! each: the registered motion over the window against the odometry's, so a registration's own
//! error enters only at the window's two ends, not once per tick (per tick, 0.05° of jitter over
//! 5 cm is a drift of 17 °/m, seventy times the 0.25 °/m to be found). A window breaks at a
//! failed registration and at a loop closure's correction. A window with a registration that
//! left the translation along the motion to the prior (a bare stretch of corridor) says nothing
//! about the translation scale: there the estimate moves with the odometry, scale error and all.
//! One whose scans were anchored along the motion, if only by the few returns of a door frame
//! ([`CALIBRATION_MIN_ALONG_INFORMATION`]), does: the estimate moves with the world then, and
//! those windows are what a corridor offers. A prior at "no systematic error" worth [`CALIBRATION_PRIOR_WEIGHT`], and forgetting over
//! [`CALIBRATION_MEMORY_M`] of travel so that a slowly changing error is followed.

use crate::geometry::{Pose2, normalize_angle_rad};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// The prior's weight in each normal equation: as many squared metres (translation, drift) or
/// squared radians (turn scale) of observations at no systematic error (one window's worth).
pub const CALIBRATION_PRIOR_WEIGHT: f64 = 0.25;
/// Observations fade with travel over this distance (a slowly changing error is followed).
pub const CALIBRATION_MEMORY_M: f64 = 100.0;
/// Estimates are clamped to these magnitudes: a translation scale within ±20 %, a heading drift
/// of at most 0.1 rad/m (5.7 °/m), a turn scale within ±20 % (beyond them the odometry is broken,
/// not miscalibrated).
pub const CALIBRATION_MAX_SCALE_ERROR: f64 = 0.2;
pub const CALIBRATION_MAX_DRIFT_RAD_PER_M: f64 = 0.1;
/// An increment longer than this (or turning more than this many radians) in one tick breaks
/// the window: a jump of the odometry, not its error.
pub const CALIBRATION_MAX_STEP_M: f64 = 0.5;
pub const CALIBRATION_MAX_TURN_RAD: f64 = 1.0;
/// A window is complete after this much travel ...
pub const CALIBRATION_WINDOW_M: f64 = 0.5;
/// ... or this much turning.
pub const CALIBRATION_WINDOW_RAD: f64 = 0.5;

/// A registration observed the translation along the motion when its scan's information along
/// the robot's heading is worth at least this many correspondences whose normals lie along it
/// (`aᵀ H a` of the unit heading `a`, per unit residual weight), even if another direction was
/// left to the prior. Measured (issue 10): with only non-degenerate windows, a corridor's door
/// frames never taught the scale, and the odometry's 1 % bias ran on along all of it; the
/// generated corridors (`gen:corridor:1`–`4`, 8 seeds each, ICP without the robust kernel)
/// ended within 0.05 m ATE in 13 of 32 trials with that rule, 22 of 32 with 0.5 here, 20 with 1.0, 17 with 0.25.
pub const CALIBRATION_MIN_ALONG_INFORMATION: f64 = 0.5;

/// Whether a registration at `heading_rad` whose scan information (per unit residual weight, see
/// [`super::IcpOutcome::scan_information`]) is `scan_information` observed the translation along
/// the motion (see [`CALIBRATION_MIN_ALONG_INFORMATION`]).
pub fn observes_translation_along(scan_information: &Matrix3<f64>, heading_rad: f64) -> bool {
    let (s, c) = heading_rad.sin_cos();
    let a = Vector3::new(c, s, 0.0);
    a.dot(&(scan_information * a)) >= CALIBRATION_MIN_ALONG_INFORMATION
}

/// The current estimate of the odometry's systematic error (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryCorrection {
    /// True translation per measured (`k`).
    pub translation_scale: f64,
    /// Heading drift to add per metre driven (`a`, radians per metre).
    pub drift_rad_per_m: f64,
    /// Fraction of a measured turn to add (`b`).
    pub turn_scale_error: f64,
}

impl Default for OdometryCorrection {
    /// No systematic error.
    fn default() -> Self {
        Self { translation_scale: 1.0, drift_rad_per_m: 0.0, turn_scale_error: 0.0 }
    }
}

/// The window being observed: where it started (estimate and odometry), the odometry pose of its
/// last tick, and what the odometry measured over it.
#[derive(Debug, Clone, Copy)]
struct Window {
    start_pose: Pose2,
    start_odom: Pose2,
    last_odom: Pose2,
    distance_m: f64,
    turn_rad: f64,
    translation_constrained: bool,
}

/// The calibration's normal equations and the window being observed.
#[derive(Debug, Clone, Default)]
pub struct OdometryCalibration {
    window: Option<Window>,
    window_ticks: u64,
    /// Σ |u|², Σ |u| · (registered increment along u).
    translation: (f64, f64),
    /// Σ [|u|, u_θ]ᵀ [|u|, u_θ] and Σ [|u|, u_θ]ᵀ (e_θ − u_θ).
    rotation_h: Matrix2<f64>,
    rotation_g: Vector2<f64>,
    observations: u64,
}

impl OdometryCalibration {
    pub fn new() -> Self {
        Self::default()
    }

    /// Accepted registrations fed so far (each starts or continues a window).
    pub fn window_ticks(&self) -> u64 {
        self.window_ticks
    }

    /// Windows observed so far.
    pub fn observations(&self) -> u64 {
        self.observations
    }

    /// The estimate: the prior's "no error" until observations say otherwise.
    pub fn correction(&self) -> OdometryCorrection {
        let w = CALIBRATION_PRIOR_WEIGHT;
        let (uu, ue) = self.translation;
        let k = (ue + w) / (uu + w);
        let h = self.rotation_h + Matrix2::identity() * w;
        let ab = h.try_inverse().map_or(Vector2::zeros(), |inv| inv * self.rotation_g);
        let clamp = |v: f64, m: f64| if v.is_finite() { v.clamp(-m, m) } else { 0.0 };
        if self.observations == 0 {
            return OdometryCorrection::default();
        }
        OdometryCorrection {
            translation_scale: 1.0 + clamp(k - 1.0, CALIBRATION_MAX_SCALE_ERROR),
            drift_rad_per_m: clamp(ab.x, CALIBRATION_MAX_DRIFT_RAD_PER_M),
            turn_scale_error: clamp(ab.y, CALIBRATION_MAX_SCALE_ERROR),
        }
    }

    /// The odometry increment `measured` (robot frame) corrected by the current estimate.
    pub fn corrected(&self, measured: Pose2) -> Pose2 {
        let c = self.correction();
        let d = measured.x_m.hypot(measured.y_m);
        Pose2::new(
            measured.x_m * c.translation_scale,
            measured.y_m * c.translation_scale,
            normalize_angle_rad(
                measured.theta_rad + c.drift_rad_per_m * d + c.turn_scale_error * measured.theta_rad,
            ),
        )
    }

    /// An accepted registration: the estimate `pose_in_map` for the odometry pose `odom`;
    /// `translation_constrained` is false when the scan left the translation along the motion to
    /// the prior (see [`observes_translation_along`]). Completes a window when it is long enough.
    pub fn on_registered(&mut self, pose_in_map: Pose2, odom: Pose2, translation_constrained: bool) {
        self.window_ticks += 1;
        let fresh = Window {
            start_pose: pose_in_map,
            start_odom: odom,
            last_odom: odom,
            distance_m: 0.0,
            turn_rad: 0.0,
            translation_constrained: true,
        };
        let Some(mut w) = self.window else {
            self.window = (pose_in_map.is_finite() && odom.is_finite()).then_some(fresh);
            return;
        };
        let u = w.last_odom.between(odom);
        let d = u.x_m.hypot(u.y_m);
        if !(pose_in_map.is_finite() && u.is_finite())
            || d > CALIBRATION_MAX_STEP_M
            || u.theta_rad.abs() > CALIBRATION_MAX_TURN_RAD
        {
            self.window = (pose_in_map.is_finite() && odom.is_finite()).then_some(fresh);
            return;
        }
        w.last_odom = odom;
        w.distance_m += d;
        w.turn_rad += u.theta_rad;
        w.translation_constrained &= translation_constrained;
        if w.distance_m < CALIBRATION_WINDOW_M && w.turn_rad.abs() < CALIBRATION_WINDOW_RAD {
            self.window = Some(w);
            return;
        }
        self.observe(&w, w.start_pose.between(pose_in_map), w.start_odom.between(odom));
        self.window = Some(fresh);
    }

    /// A tick that was no accepted registration, or an estimate moved by a loop closure: the
    /// window breaks (the next accepted registration starts a new one).
    pub fn interrupt(&mut self) {
        self.window = None;
    }

    /// One complete window: what was registered and what the odometry measured over it.
    fn observe(&mut self, w: &Window, registered: Pose2, measured: Pose2) {
        let fade = (-w.distance_m / CALIBRATION_MEMORY_M).exp();
        self.translation.0 *= fade;
        self.translation.1 *= fade;
        self.rotation_h *= fade;
        self.rotation_g *= fade;
        let m = measured.x_m.hypot(measured.y_m);
        if w.translation_constrained && m > 0.0 {
            let along = (registered.x_m * measured.x_m + registered.y_m * measured.y_m) / m;
            self.translation.0 += m * m;
            self.translation.1 += m * along;
        }
        let x = Vector2::new(w.distance_m, w.turn_rad);
        let y = normalize_angle_rad(registered.theta_rad - measured.theta_rad);
        self.rotation_h += x * x.transpose();
        self.rotation_g += x * y;
        self.observations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A robot that drives 0.05 m per tick, turning on the spot now and then, with odometry that
    /// reads 1 % long, drifts 0.25 °/m and reads turns 2 % short; each registered estimate is the
    /// truth off by up to 3 mm and 0.03°. Returns the calibration after `ticks`, fed through
    /// `feed` (which may interrupt or mark ticks unconstrained).
    fn drive(
        ticks: u32,
        mut feed: impl FnMut(u32, &mut OdometryCalibration, Pose2, Pose2),
    ) -> OdometryCalibration {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut cal = OdometryCalibration::new();
        let drift = 0.25f64.to_radians();
        let (mut truth, mut odom) = (Pose2::default(), Pose2::default());
        for tick in 0..ticks {
            let turning = (tick / 50) % 4 == 3;
            let step = if turning { Pose2::new(0.0, 0.0, 0.15) } else { Pose2::new(0.05, 0.0, 0.0) };
            truth = truth.compose(step);
            let d = step.x_m;
            odom = odom.compose(Pose2::new(d * 1.01, 0.0, step.theta_rad / 1.02 + drift * d * 1.01));
            let noise = Pose2::new(
                rng.random_range(-0.003..0.003),
                rng.random_range(-0.003..0.003),
                rng.random_range(-0.03f64..0.03).to_radians(),
            );
            feed(tick, &mut cal, truth.compose(noise), odom);
        }
        cal
    }

    #[test]
    fn the_systematic_error_is_recovered_from_noisy_registrations() {
        let cal = drive(4000, |_, cal, pose, odom| cal.on_registered(pose, odom, true));
        let c = cal.correction();
        let drift = 0.25f64.to_radians();
        assert!((c.translation_scale - 1.0 / 1.01).abs() < 1e-3, "{c:?}");
        assert!((c.drift_rad_per_m + drift / 1.01).abs() < 0.03f64.to_radians(), "{c:?}");
        assert!((c.turn_scale_error - 0.02).abs() < 2e-3, "{c:?}");
        // The corrected odometry of a straight metre is within a millimetre and 0.03° of the truth.
        let m = cal.corrected(Pose2::new(1.01, 0.0, drift * 1.01));
        assert!((m.x_m - 1.0).abs() < 1e-3 && m.theta_rad.abs() < 0.03f64.to_radians(), "{m:?}");
    }

    #[test]
    fn unconstrained_translation_teaches_only_the_rotation_and_interruptions_lose_nothing_else() {
        // Every tick leaves translation to the prior: the scale stays at the prior's 1, the
        // rotation is still learnt. Every 25th tick a failed registration breaks the window.
        let cal =
            drive(
                4000,
                |tick, cal, pose, odom| {
                    if tick % 25 == 24 { cal.interrupt() } else { cal.on_registered(pose, odom, false) }
                },
            );
        let c = cal.correction();
        assert_eq!(c.translation_scale, 1.0, "{c:?}");
        assert!((c.drift_rad_per_m + 0.25f64.to_radians() / 1.01).abs() < 0.05f64.to_radians(), "{c:?}");
        assert!(cal.observations() > 0);
    }

    #[test]
    fn without_observations_the_odometry_is_taken_as_it_reads() {
        let cal = OdometryCalibration::new();
        let u = Pose2::new(0.05, 0.01, 0.02);
        assert_eq!(cal.corrected(u), u);
        assert_eq!(cal.correction(), OdometryCorrection::default());
    }

    #[test]
    fn jumps_and_non_finite_poses_start_a_new_window_and_observe_nothing() {
        let mut cal = OdometryCalibration::new();
        cal.on_registered(Pose2::default(), Pose2::default(), true);
        cal.on_registered(Pose2::new(3.0, 0.0, 0.0), Pose2::new(3.0, 0.0, 0.0), true);
        cal.on_registered(Pose2::new(f64::NAN, 0.0, 0.0), Pose2::new(3.05, 0.0, 0.0), true);
        cal.on_registered(Pose2::new(3.1, 0.0, 0.0), Pose2::new(f64::INFINITY, 0.0, 0.0), true);
        assert_eq!(cal.observations(), 0);
        assert_eq!(cal.corrected(Pose2::new(0.05, 0.0, 0.0)), Pose2::new(0.05, 0.0, 0.0));
    }

    #[test]
    fn an_absurd_error_is_clamped() {
        // Registered twice as far as the odometry says; then turning 1 rad per metre it says is
        // straight.
        let (mut long, mut turning) = (OdometryCalibration::new(), OdometryCalibration::new());
        for i in 0..2000 {
            let t = f64::from(i);
            long.on_registered(Pose2::new(0.1 * t, 0.0, 0.0), Pose2::new(0.05 * t, 0.0, 0.0), true);
            turning.on_registered(Pose2::new(0.0, 0.0, 0.05 * t), Pose2::new(0.05 * t, 0.0, 0.0), false);
        }
        assert_eq!(long.correction().translation_scale, 1.0 + CALIBRATION_MAX_SCALE_ERROR);
        assert_eq!(turning.correction().drift_rad_per_m, CALIBRATION_MAX_DRIFT_RAD_PER_M);
    }

    /// A corridor along x seen from a robot heading along it: 300 returns on its walls (normals
    /// along y) and a door frame's few (normals along x). The walls alone leave the motion to the
    /// prior; one return along the heading is enough to observe it, half of one is the threshold,
    /// and information across the heading never is.
    #[test]
    fn a_door_frame_s_few_returns_observe_the_translation_along_a_corridor() {
        let rows = |n_along: f64| {
            let across = Vector3::new(0.0, 1.0, 0.3);
            let along = Vector3::new(1.0, 0.0, -0.5);
            across * across.transpose() * 300.0 + along * along.transpose() * n_along
        };
        assert!(!observes_translation_along(&rows(0.0), 0.0));
        assert!(!observes_translation_along(&rows(0.4), 0.0));
        assert!(observes_translation_along(&rows(CALIBRATION_MIN_ALONG_INFORMATION), 0.0));
        assert!(observes_translation_along(&rows(1.0), 0.0));
        // Heading across the corridor: the walls' information is along the motion.
        assert!(observes_translation_along(&rows(0.0), std::f64::consts::FRAC_PI_2));
        // A door frame's 1.5 returns alone, the robot heading 60° off them (cos² 60° = 1/4 of
        // 1.5 is below a half) or 30° off them (3/4 of 1.5 is above).
        let frame_only = rows(1.5) - rows(0.0);
        assert!(!observes_translation_along(&frame_only, 60f64.to_radians()));
        assert!(observes_translation_along(&frame_only, 30f64.to_radians()));
    }
}
