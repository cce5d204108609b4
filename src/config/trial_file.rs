//! [`TrialFile`]: a trial configuration as written in TOML, one section per table (`[trial]`, `[laser]`,
//! `[drive]`, `[odometry]`, `[map]`, `[explorer]`, `[dt]`, `[localization]`, `[slam]`), every key optional
//! and unknown keys rejected.

use serde::Deserialize;

/// The raw trial configuration as written in a TOML file: every key optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialFile {
    #[serde(default)]
    pub trial: TrialSection,
    #[serde(default)]
    pub laser: LaserSection,
    #[serde(default)]
    pub drive: DriveSection,
    #[serde(default)]
    pub odometry: OdometrySection,
    #[serde(default)]
    pub map: MapSection,
    #[serde(default)]
    pub explorer: ExplorerSection,
    #[serde(default)]
    pub dt: DtSection,
    #[serde(default)]
    pub localization: LocalizationSection,
    #[serde(default)]
    pub slam: SlamSection,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialSection {
    pub world: Option<String>,
    /// `[x_m, y_m, theta_deg]` or `"auto"`.
    pub start: Option<StartValue>,
    pub strategy: Option<String>,
    pub seed: Option<u64>,
    pub dt_s: Option<f64>,
    pub sim_time_cap_s: Option<f64>,
}

/// `trial.start` as written: a pose `[x_m, y_m, theta_deg]` or a keyword (`"auto"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum StartValue {
    Pose([f64; 3]),
    Keyword(String),
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserSection {
    pub beam_count: Option<usize>,
    pub fov_deg: Option<f64>,
    pub range_max_m: Option<f64>,
    pub range_noise_sigma_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSection {
    pub footprint_radius_m: Option<f64>,
    pub v_max_m_s: Option<f64>,
    pub omega_max_rad_s: Option<f64>,
    pub accel_max_m_s2: Option<f64>,
    pub angular_accel_max_rad_s2: Option<f64>,
    pub lookahead_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometrySection {
    pub translation_sigma_frac: Option<f64>,
    pub translation_bias_frac: Option<f64>,
    pub rotation_sigma_rad_per_m: Option<f64>,
    pub rotation_sigma_frac: Option<f64>,
    pub rotation_bias_rad_per_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSection {
    pub resolution_m: Option<f64>,
    pub margin_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplorerSection {
    pub p_free: Option<f64>,
    pub d_max_m: Option<f64>,
    pub goal_tolerance_m: Option<f64>,
    pub goal_timeout_min_s: Option<f64>,
    pub goal_timeout_per_m_s: Option<f64>,
    pub max_stuck_attempts: Option<u32>,
}

/// Parameters of the decision-theoretic strategy (`dt`).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DtSection {
    pub samples: Option<usize>,
    pub lambda: Option<f64>,
    pub sample_radius_m: Option<f64>,
}

impl TrialFile {
    /// Parses TOML text; `origin` names the file in errors.
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizationSection {
    /// `truth` or `slam`.
    pub mode: Option<String>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlamSection {
    pub min_point_distance_m: Option<f64>,
    pub max_iterations: Option<u32>,
    pub correspondence_start_m: Option<f64>,
    pub correspondence_end_m: Option<f64>,
    pub convergence_translation_m: Option<f64>,
    pub convergence_rotation_deg: Option<f64>,
    pub min_correspondences: Option<u32>,
    pub max_rmse_m: Option<f64>,
    pub max_correction_m: Option<f64>,
    pub max_correction_deg: Option<f64>,
    pub degenerate_information: Option<f64>,
    pub odometry_prior: Option<bool>,
    pub odometry_calibration: Option<bool>,
    pub scan_sigma_m: Option<f64>,
    pub normal_radius_m: Option<f64>,
    pub anchor_averaging_gate_m: Option<f64>,
    pub pose_sigma_floor_m: Option<f64>,
    pub pose_sigma_floor_deg: Option<f64>,
    pub max_odometry_disagreement_chi2: Option<f64>,
    pub heading_reference_weight: Option<f64>,
    pub loop_closure: Option<bool>,
    pub loop_check_every_m: Option<f64>,
    pub loop_search_radius_m: Option<f64>,
    pub loop_min_travel_m: Option<f64>,
    pub loop_search_half_width_m: Option<f64>,
    pub loop_search_half_angle_deg: Option<f64>,
    pub loop_min_score: Option<f64>,
    pub loop_max_ambiguity: Option<f64>,
}
