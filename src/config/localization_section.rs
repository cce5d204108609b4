//! The `[localization]` and `[slam]` sections of a trial file, resolved.

use super::trial_config::{non_negative, positive};
use super::{ConfigError, TrialFile};
use crate::nodes::{LaserConfig, LocalizationConfig, LocalizationMode, OdometryNoise};
use crate::slam::{
    OdometryModel, SlamConfig, anchor_averaging_gate_for_range_noise, normal_radius_for_range_noise,
};

/// The `[localization]` and `[slam]` sections, resolved; the estimator's odometry model is the
/// drive's `[odometry]` noise with its bias counted as noise (the robot does not know the bias).
pub(super) fn resolve_localization(
    file: &TrialFile,
    laser: &LaserConfig,
    odometry: &OdometryNoise,
) -> Result<LocalizationConfig, ConfigError> {
    let beam_count = laser.beam_count;
    let mode = match &file.localization.mode {
        Some(m) => m.parse::<LocalizationMode>().map_err(|_| ConfigError::Invalid {
            key: "localization.mode",
            what: "'truth' or 'slam'",
            value: m.clone(),
        })?,
        None => LocalizationMode::default(),
    };
    let s = &file.slam;
    let mut slam = SlamConfig::default();
    if let Some(v) = s.min_point_distance_m {
        slam.min_point_distance_m = positive("slam.min_point_distance_m", v)?;
    }
    if let Some(n) = s.max_iterations {
        if n == 0 {
            return Err(ConfigError::Invalid {
                key: "slam.max_iterations",
                what: "at least 1",
                value: "0".into(),
            });
        }
        slam.max_iterations = n;
    }
    if let Some(v) = s.correspondence_start_m {
        slam.correspondence_start_m = positive("slam.correspondence_start_m", v)?;
    }
    if let Some(v) = s.correspondence_end_m {
        slam.correspondence_end_m = positive("slam.correspondence_end_m", v)?;
    }
    if slam.correspondence_end_m > slam.correspondence_start_m {
        return Err(ConfigError::Invalid {
            key: "slam.correspondence_end_m",
            what: "at most slam.correspondence_start_m",
            value: slam.correspondence_end_m.to_string(),
        });
    }
    if let Some(v) = s.convergence_translation_m {
        slam.convergence_translation_m = positive("slam.convergence_translation_m", v)?;
    }
    if let Some(v) = s.convergence_rotation_deg {
        slam.convergence_rotation_rad = positive("slam.convergence_rotation_deg", v)?.to_radians();
    }
    if let Some(n) = s.min_correspondences {
        if n < 3 {
            return Err(ConfigError::Invalid {
                key: "slam.min_correspondences",
                what: "at least 3 (a planar pose has three unknowns)",
                value: n.to_string(),
            });
        }
        slam.min_correspondences = n;
    }
    if let Some(v) = s.max_rmse_m {
        slam.max_rmse_m = positive("slam.max_rmse_m", v)?;
    }
    if let Some(v) = s.max_correction_m {
        slam.max_correction_m = positive("slam.max_correction_m", v)?;
    }
    if let Some(v) = s.max_correction_deg {
        slam.max_correction_rad = positive("slam.max_correction_deg", v)?.to_radians();
    }
    if let Some(v) = s.degenerate_information {
        slam.degenerate_information = non_negative("slam.degenerate_information", v)?;
    }
    if let Some(v) = s.odometry_prior {
        slam.odometry_prior = v;
    }
    if let Some(v) = s.odometry_calibration {
        slam.odometry_calibration = v;
    }
    if let Some(v) = s.scan_sigma_m {
        slam.scan_sigma_m = positive("slam.scan_sigma_m", v)?;
    }
    // Unset: sized for the laser's range noise (a normal fitted over the neighbourhood tilts by
    // about noise / radius; `slam::NORMAL_RADIUS_NOISE_REFERENCE_M` has the measurements).
    slam.normal_radius_m = match s.normal_radius_m {
        Some(v) => positive("slam.normal_radius_m", v)?,
        None => normal_radius_for_range_noise(laser.range_noise_sigma_m),
    };
    // Unset: three σ of the laser's range noise (`slam::ANCHOR_AVERAGING_GATE_SIGMAS`); 0: off.
    slam.anchor_averaging_gate_m = match s.anchor_averaging_gate_m {
        Some(v) => non_negative("slam.anchor_averaging_gate_m", v)?,
        None => anchor_averaging_gate_for_range_noise(laser.range_noise_sigma_m),
    };
    if let Some(v) = s.pose_sigma_floor_m {
        slam.pose_sigma_floor_m = positive("slam.pose_sigma_floor_m", v)?;
    }
    if let Some(v) = s.pose_sigma_floor_deg {
        slam.pose_sigma_floor_rad = positive("slam.pose_sigma_floor_deg", v)?.to_radians();
    }
    if let Some(v) = s.max_odometry_disagreement_chi2 {
        slam.max_odometry_disagreement_chi2 = positive("slam.max_odometry_disagreement_chi2", v)?;
    }
    if let Some(v) = s.heading_reference_weight {
        slam.heading_reference_weight = non_negative("slam.heading_reference_weight", v)?;
    }
    slam.range_noise_sigma_m = laser.range_noise_sigma_m;
    let l = &mut slam.loop_closure;
    if let Some(v) = s.loop_closure {
        l.enabled = v;
    }
    if let Some(v) = s.loop_check_every_m {
        l.check_every_m = positive("slam.loop_check_every_m", v)?;
    }
    if let Some(v) = s.loop_search_radius_m {
        l.search_radius_m = positive("slam.loop_search_radius_m", v)?;
    }
    if let Some(v) = s.loop_min_travel_m {
        l.min_travel_m = positive("slam.loop_min_travel_m", v)?;
    }
    if let Some(v) = s.loop_search_half_width_m {
        l.search_half_width_m = positive("slam.loop_search_half_width_m", v)?;
    }
    if let Some(v) = s.loop_search_half_angle_deg {
        l.search_half_angle_rad = positive("slam.loop_search_half_angle_deg", v)?.to_radians();
    }
    for (key, value, target) in [
        ("slam.loop_min_score", s.loop_min_score, &mut l.min_score),
        ("slam.loop_max_ambiguity", s.loop_max_ambiguity, &mut l.max_ambiguity),
    ] {
        if let Some(v) = value {
            if !(v > 0.0 && v <= 1.0) {
                return Err(ConfigError::Invalid { key, what: "a number in (0, 1]", value: v.to_string() });
            }
            *target = v;
        }
    }
    slam.odometry_model = OdometryModel {
        translation_sigma_frac: odometry.translation_sigma_frac.hypot(odometry.translation_bias_frac),
        rotation_sigma_rad_per_m: odometry.rotation_sigma_rad_per_m.hypot(odometry.rotation_bias_rad_per_m),
        rotation_sigma_frac: odometry.rotation_sigma_frac,
    };
    Ok(LocalizationConfig { mode, slam, beam_count })
}
