use super::rng_stream;
use crate::message::{Scan, TruePose};
use crate::world::World;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// Simulates the scanner on the world's ground truth: one scan per tick from the true pose.
pub struct SensorNode {
    config: LaserConfig,
    world: Arc<World>,
    rng: ChaCha8Rng,
}

impl SensorNode {
    pub fn new(config: LaserConfig, world: Arc<World>, seed: u64) -> Self {
        Self { config, world, rng: rng_stream::rng(seed, rng_stream::SENSOR) }
    }

    pub fn config(&self) -> &LaserConfig {
        &self.config
    }

    pub fn step(&mut self, pose: &TruePose) -> Scan {
        let p = pose.true_pose_in_world;
        let angle_min_rad = self.config.angle_min_rad();
        let angle_increment_rad = self.config.angle_increment_rad();
        let origin = p.position();
        let sigma = self.config.range_noise_sigma_m;
        let range_max = self.config.range_max_m;
        let ranges_m = (0..self.config.beam_count)
            .map(|i| {
                let angle = p.theta_rad + angle_min_rad + i as f64 * angle_increment_rad;
                match self.world.cast_ray(origin, angle, range_max) {
                    Some(r) => {
                        let noise: f64 =
                            if sigma > 0.0 { self.rng.sample::<f64, _>(StandardNormal) * sigma } else { 0.0 };
                        (r + noise).clamp(0.0, range_max) as f32
                    }
                    None => f32::INFINITY,
                }
            })
            .collect();
        Scan { tick: pose.tick, angle_min_rad, angle_increment_rad, range_max_m: range_max as f32, ranges_m }
    }
}
