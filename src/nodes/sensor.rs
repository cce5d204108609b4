//! [`SensorNode`]: the simulated laser scanner (by default the SICK LMS 200 of Holz et al. 2010, sec. 3.1),
//! one scan per tick cast from the true pose on the world's ground truth, with seeded Gaussian range noise.

use super::rng_stream;
use crate::geometry::LaserConfig;
use crate::message::{Scan, TruePose};
use crate::world::World;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::sync::Arc;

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
