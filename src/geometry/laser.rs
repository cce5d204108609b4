//! The simulated laser scanner's configuration: the SICK LMS 200 of Holz et al. 2010, sec. 3.1,
//! and the directions of a scan's beams relative to the sensor's heading.

use serde::{Deserialize, Serialize};

/// SICK LMS 200 as in Holz et al. 2010, sec. 3.1: 180° field of view at 1° resolution.
pub const LMS200_BEAM_COUNT: usize = 181;
/// SICK LMS 200 field of view (Holz et al. 2010, sec. 3.1).
pub const LMS200_FOV_DEG: f64 = 180.0;
/// Default maximum range: 8 m, the LMS 200's range setting for mm resolution.
pub const LMS200_RANGE_MAX_M: f64 = 8.0;
/// Default range noise σ: 1 cm (the LMS 200 data sheet's systematic error is ±15 mm at 8 m).
pub const LMS200_RANGE_SIGMA_M: f64 = 0.01;

/// The simulated laser scanner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaserConfig {
    pub beam_count: usize,
    pub fov_deg: f64,
    pub range_max_m: f64,
    pub range_noise_sigma_m: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self {
            beam_count: LMS200_BEAM_COUNT,
            fov_deg: LMS200_FOV_DEG,
            range_max_m: LMS200_RANGE_MAX_M,
            range_noise_sigma_m: LMS200_RANGE_SIGMA_M,
        }
    }
}

impl LaserConfig {
    pub fn angle_min_rad(&self) -> f64 {
        -self.fov_deg.to_radians() / 2.0
    }

    pub fn angle_increment_rad(&self) -> f64 {
        if self.beam_count > 1 { self.fov_deg.to_radians() / (self.beam_count - 1) as f64 } else { 0.0 }
    }
}
