//! [`TrialConfig`]: a trial's configuration resolved from a [`TrialFile`] ([`TrialConfig::resolve`]), every
//! value validated ([`ConfigError`] names the key), and the map geometry, localization and explorer nodes
//! every runtime builds from it.

use super::TrialFile;
use super::trial_file::StartValue;
use crate::geometry::{LaserConfig, Pose2};
use crate::grid::TraversabilityParams;
use crate::nodes::{DriveConfig, ExplorerConfig, LocalizationConfig, MapConfig};
use crate::strategy::{DecisionTheoreticParams, StrategyConfig, StrategyKind, UnknownStrategy};
use crate::world::{START_AUTO, StartPose};
use serde::{Deserialize, Serialize};

/// Default tick length: 0.1 s, a 10 Hz control and scan cycle (the LMS 200 scans at up to 75 Hz;
/// 10 Hz is the rate of the paper-era Player/Stage setups).
pub const TICK_DT_DEFAULT_S: f64 = 0.1;
/// Default cap on simulated time, one hour: far beyond what any strategy needs on the paper's worlds.
pub const SIM_TIME_CAP_DEFAULT_S: f64 = 3600.0;
/// The world explored when none is named.
pub const WORLD_DEFAULT: &str = "cave";

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("{key} must be {what}, got {value}")]
    Invalid { key: &'static str, what: &'static str, value: String },
    #[error(transparent)]
    Strategy(#[from] UnknownStrategy),
}

/// A fully resolved, validated trial configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialConfig {
    pub world: String,
    /// `None`: the world's own start pose (for a bare map, the widest free cell).
    pub start: Option<StartPose>,
    pub strategy: StrategyKind,
    pub seed: u64,
    pub dt_s: f64,
    pub sim_time_cap_s: f64,
    pub laser: LaserConfig,
    pub drive: DriveConfig,
    pub map: MapConfig,
    pub explorer: ExplorerConfig,
    pub localization: LocalizationConfig,
}

pub(super) fn positive(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::Invalid { key, what: "a positive number", value: v.to_string() })
    }
}

pub(super) fn non_negative(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::Invalid { key, what: "a non-negative number", value: v.to_string() })
    }
}

pub(super) fn finite(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::Invalid { key, what: "a finite number", value: v.to_string() })
    }
}

impl TrialConfig {
    /// Defaults, overridden by what `file` sets, validated.
    pub fn resolve(file: &TrialFile) -> Result<Self, ConfigError> {
        let t = &file.trial;
        let start = match &t.start {
            Some(StartValue::Pose([x, y, th])) => Some(StartPose::At(Pose2::new(
                finite("trial.start x", *x)?,
                finite("trial.start y", *y)?,
                finite("trial.start theta_deg", *th)?.to_radians(),
            ))),
            Some(StartValue::Keyword(k)) if k == START_AUTO => Some(StartPose::Auto),
            Some(StartValue::Keyword(k)) => {
                return Err(ConfigError::Invalid {
                    key: "trial.start",
                    what: "[x_m, y_m, theta_deg] or \"auto\"",
                    value: format!("\"{k}\""),
                });
            }
            None => None,
        };
        let strategy = match &t.strategy {
            Some(s) => s.parse()?,
            None => StrategyKind::Closest,
        };

        let mut laser = LaserConfig::default();
        let l = &file.laser;
        if let Some(n) = l.beam_count {
            if !(2..=100_000).contains(&n) {
                return Err(ConfigError::Invalid {
                    key: "laser.beam_count",
                    what: "between 2 and 100000",
                    value: n.to_string(),
                });
            }
            laser.beam_count = n;
        }
        if let Some(v) = l.fov_deg {
            laser.fov_deg = positive("laser.fov_deg", v)?;
            if v > 360.0 {
                return Err(ConfigError::Invalid {
                    key: "laser.fov_deg",
                    what: "at most 360",
                    value: v.to_string(),
                });
            }
        }
        if let Some(v) = l.range_max_m {
            laser.range_max_m = positive("laser.range_max_m", v)?;
        }
        if let Some(v) = l.range_noise_sigma_m {
            laser.range_noise_sigma_m = non_negative("laser.range_noise_sigma_m", v)?;
        }

        let mut drive = DriveConfig::default();
        let d = &file.drive;
        if let Some(v) = d.footprint_radius_m {
            drive.footprint_radius_m = positive("drive.footprint_radius_m", v)?;
        }
        if let Some(v) = d.v_max_m_s {
            drive.v_max_m_s = positive("drive.v_max_m_s", v)?;
        }
        if let Some(v) = d.omega_max_rad_s {
            drive.omega_max_rad_s = positive("drive.omega_max_rad_s", v)?;
        }
        if let Some(v) = d.accel_max_m_s2 {
            drive.accel_max_m_s2 = positive("drive.accel_max_m_s2", v)?;
        }
        if let Some(v) = d.angular_accel_max_rad_s2 {
            drive.angular_accel_max_rad_s2 = positive("drive.angular_accel_max_rad_s2", v)?;
        }
        if let Some(v) = d.lookahead_m {
            drive.follower.lookahead_m = positive("drive.lookahead_m", v)?;
        }
        let o = &file.odometry;
        let n = &mut drive.odometry_noise;
        if let Some(v) = o.translation_sigma_frac {
            n.translation_sigma_frac = non_negative("odometry.translation_sigma_frac", v)?;
        }
        if let Some(v) = o.translation_bias_frac {
            n.translation_bias_frac = finite("odometry.translation_bias_frac", v)?;
        }
        if let Some(v) = o.rotation_sigma_rad_per_m {
            n.rotation_sigma_rad_per_m = non_negative("odometry.rotation_sigma_rad_per_m", v)?;
        }
        if let Some(v) = o.rotation_sigma_frac {
            n.rotation_sigma_frac = non_negative("odometry.rotation_sigma_frac", v)?;
        }
        if let Some(v) = o.rotation_bias_rad_per_m {
            n.rotation_bias_rad_per_m = finite("odometry.rotation_bias_rad_per_m", v)?;
        }

        let mut map = MapConfig::default();
        if let Some(v) = file.map.resolution_m {
            map.resolution_m = positive("map.resolution_m", v)?;
        }
        if let Some(v) = file.map.margin_m {
            map.margin_m = non_negative("map.margin_m", v)?;
        }

        let e = &file.explorer;
        let mut traversability = TraversabilityParams::default();
        if let Some(v) = e.p_free {
            if !(v.is_finite() && (0.0..0.5).contains(&v)) {
                return Err(ConfigError::Invalid {
                    key: "explorer.p_free",
                    what: "a number in [0, 0.5)",
                    value: v.to_string(),
                });
            }
            traversability.p_free = v as f32;
        }
        if let Some(v) = e.d_max_m {
            traversability.clearance_m = non_negative("explorer.d_max_m", v)?;
        }
        let mut dt = DecisionTheoreticParams { sensor: laser, ..DecisionTheoreticParams::default() };
        if let Some(n) = file.dt.samples {
            if n == 0 {
                return Err(ConfigError::Invalid {
                    key: "dt.samples",
                    what: "at least 1",
                    value: n.to_string(),
                });
            }
            dt.samples = n;
        }
        if let Some(v) = file.dt.lambda {
            dt.lambda_per_m = non_negative("dt.lambda", v)?;
        }
        if let Some(v) = file.dt.sample_radius_m {
            dt.sample_radius_m = positive("dt.sample_radius_m", v)?;
        }
        let mut explorer = ExplorerConfig {
            strategy: StrategyConfig { kind: strategy, dt, ..StrategyConfig::default() },
            traversability,
            footprint_radius_m: drive.footprint_radius_m,
            ..ExplorerConfig::default()
        };
        if let Some(v) = e.goal_tolerance_m {
            explorer.goal_tolerance_m = positive("explorer.goal_tolerance_m", v)?;
        }
        if let Some(v) = e.goal_timeout_min_s {
            explorer.goal_timeout_min_s = positive("explorer.goal_timeout_min_s", v)?;
        }
        if let Some(v) = e.goal_timeout_per_m_s {
            explorer.goal_timeout_per_m_s = non_negative("explorer.goal_timeout_per_m_s", v)?;
        }
        if let Some(n) = e.max_stuck_attempts {
            if n == 0 {
                return Err(ConfigError::Invalid {
                    key: "explorer.max_stuck_attempts",
                    what: "at least 1",
                    value: "0".into(),
                });
            }
            explorer.max_stuck_attempts = n;
        }

        let localization =
            super::localization_section::resolve_localization(file, &laser, &drive.odometry_noise)?;

        Ok(Self {
            world: t.world.clone().unwrap_or_else(|| WORLD_DEFAULT.to_string()),
            start,
            strategy,
            seed: t.seed.unwrap_or(1),
            dt_s: positive("trial.dt_s", t.dt_s.unwrap_or(TICK_DT_DEFAULT_S))?,
            sim_time_cap_s: positive(
                "trial.sim_time_cap_s",
                t.sim_time_cap_s.unwrap_or(SIM_TIME_CAP_DEFAULT_S),
            )?,
            laser,
            drive,
            map,
            explorer,
            localization,
        })
    }
}

impl TrialConfig {
    /// The map's grid for this trial in `world`: the world's extent plus the configured margin.
    pub fn map_geometry(&self, world: &crate::world::World) -> crate::grid::GridGeometry {
        let g = world.geometry();
        self.map.geometry_for(g.origin, g.max_corner())
    }

    /// The trial's localization node over a map of `map_geometry`: one construction for every
    /// runtime and for a replay, so that all of them compute the same.
    pub fn localization_node(
        &self,
        map_geometry: crate::grid::GridGeometry,
    ) -> crate::nodes::LocalizationNode {
        crate::nodes::LocalizationNode::new(&self.localization, map_geometry)
    }

    /// The trial's explorer node over a map of `map_geometry` (see [`Self::localization_node`]).
    pub fn explorer_node(&self, map_geometry: crate::grid::GridGeometry) -> crate::nodes::ExplorerNode {
        crate::nodes::ExplorerNode::new(self.explorer.clone(), self.dt_s, map_geometry, self.seed)
            .with_scan_history(self.localization.keeps_scan_history())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_paper_defaults() {
        let c = TrialConfig::resolve(&TrialFile::default()).unwrap();
        assert_eq!(c.world, "cave");
        assert_eq!(c.explorer.traversability.p_free, 0.25);
        assert_eq!(c.explorer.traversability.clearance_m, 0.30);
        assert_eq!(c.laser.beam_count, 181);
        assert_eq!(c.map.resolution_m, 0.05);
    }

    #[test]
    fn bad_values_name_their_key() {
        let f = TrialFile::from_toml("[laser]\nrange_max_m = -1.0\n").unwrap();
        let e = TrialConfig::resolve(&f).unwrap_err().to_string();
        assert!(e.contains("laser.range_max_m") && e.contains("-1"), "{e}");
        let f = TrialFile::from_toml("[trial]\nstrategy = \"nope\"\n").unwrap();
        assert!(TrialConfig::resolve(&f).unwrap_err().to_string().contains("unknown strategy 'nope'"));
        assert!(TrialFile::from_toml("[laser]\nbeams = 3\n").is_err());
        let f = TrialFile::from_toml("[slam]\nheading_reference_weight = -0.5\n").unwrap();
        let e = TrialConfig::resolve(&f).unwrap_err().to_string();
        assert!(e.contains("slam.heading_reference_weight") && e.contains("-0.5"), "{e}");
        let f = TrialFile::from_toml(
            "[slam]\nheading_reference_weight = 0\n[laser]\nrange_noise_sigma_m = 0.02\n",
        );
        let c = TrialConfig::resolve(&f.unwrap()).unwrap();
        assert_eq!(
            (c.localization.slam.heading_reference_weight, c.localization.slam.range_noise_sigma_m),
            (0.0, 0.02)
        );
    }

    #[test]
    fn the_normal_radius_follows_the_laser_noise_unless_set() {
        let radius = |toml: &str| {
            TrialConfig::resolve(&TrialFile::from_toml(toml).unwrap())
                .map(|c| c.localization.slam.normal_radius_m)
        };
        // 15 cm for the default 1 cm laser and anything quieter; 15 cm per centimetre above.
        assert_eq!(radius("").unwrap(), 0.15);
        assert_eq!(radius("[laser]\nrange_noise_sigma_m = 0.0\n").unwrap(), 0.15);
        assert_eq!(radius("[laser]\nrange_noise_sigma_m = 0.005\n").unwrap(), 0.15);
        assert!((radius("[laser]\nrange_noise_sigma_m = 0.03\n").unwrap() - 0.45).abs() < 1e-12);
        // Set, it is taken as it is, whatever the laser.
        assert_eq!(
            radius("[laser]\nrange_noise_sigma_m = 0.03\n[slam]\nnormal_radius_m = 0.2\n").unwrap(),
            0.2
        );
        for bad in ["0.0", "-0.1", "nan"] {
            let e = radius(&format!("[slam]\nnormal_radius_m = {bad}\n")).unwrap_err().to_string();
            assert!(e.contains("slam.normal_radius_m"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_anchor_averaging_gate_is_three_sigma_of_the_laser_unless_set() {
        let gate = |toml: &str| {
            TrialConfig::resolve(&TrialFile::from_toml(toml).unwrap())
                .map(|c| c.localization.slam.anchor_averaging_gate_m)
        };
        assert!((gate("").unwrap() - 0.03).abs() < 1e-15);
        assert!((gate("[laser]\nrange_noise_sigma_m = 0.02\n").unwrap() - 0.06).abs() < 1e-15);
        assert_eq!(gate("[laser]\nrange_noise_sigma_m = 0.0\n").unwrap(), 0.0);
        assert_eq!(gate("[slam]\nanchor_averaging_gate_m = 0.0\n").unwrap(), 0.0, "0 switches it off");
        assert_eq!(
            gate("[laser]\nrange_noise_sigma_m = 0.02\n[slam]\nanchor_averaging_gate_m = 0.01\n").unwrap(),
            0.01
        );
        for bad in ["-0.01", "nan", "inf"] {
            let e = gate(&format!("[slam]\nanchor_averaging_gate_m = {bad}\n")).unwrap_err().to_string();
            assert!(e.contains("slam.anchor_averaging_gate_m"), "{bad}: {e}");
        }
    }

    #[test]
    fn start_is_a_pose_or_auto() {
        let f = TrialFile::from_toml("[trial]\nstart = \"auto\"\n").unwrap();
        assert_eq!(TrialConfig::resolve(&f).unwrap().start, Some(StartPose::Auto));
        let f = TrialFile::from_toml("[trial]\nstart = [1.0, 2.0, 90.0]\n").unwrap();
        let Some(StartPose::At(p)) = TrialConfig::resolve(&f).unwrap().start else { panic!("a pose") };
        assert!((p.x_m, p.y_m) == (1.0, 2.0) && (p.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let f = TrialFile::from_toml("[trial]\nstart = \"centre\"\n").unwrap();
        let e = TrialConfig::resolve(&f).unwrap_err().to_string();
        assert!(e.contains("trial.start") && e.contains("auto") && e.contains("centre"), "{e}");
    }

    #[test]
    fn shipped_default_config_parses_to_the_defaults() {
        let text = include_str!("../../config/trial.toml");
        let c = TrialConfig::resolve(&TrialFile::from_toml(text).unwrap()).unwrap();
        assert_eq!(c, TrialConfig::resolve(&TrialFile::default()).unwrap());
    }
}
