//! [`SlamConfig`]: the parameters of the ICP scan-to-map registration and its point map (Holz et al. 2010,
//! sec. 2.1), each default a named constant with its reason, and the odometry noise the estimator assumes
//! ([`OdometryModel`]).

use serde::{Deserialize, Serialize};

/// Minimum distance between two points of the map's point cloud: a new point is stored only when
/// no stored point lies closer (Holz et al. 2010, sec. 2.1: "only points that add information").
pub const MIN_POINT_DISTANCE_DEFAULT_M: f64 = 0.05;
/// ICP iterations at most per registration. Registrations from an odometry prediction converge in
/// 5 to 7 on the shipped worlds; the cap only bounds the worst case.
pub const MAX_ITERATIONS_DEFAULT: u32 = 30;
/// Correspondence gate of the first iteration: wide enough for a 20 cm / 5 degree prediction error
/// at the ranges that dominate indoor scans.
pub const CORRESPONDENCE_START_DEFAULT_M: f64 = 0.5;
/// Correspondence gate that the schedule shrinks to (halving per iteration): outlier rejection by
/// distance once the alignment is close.
pub const CORRESPONDENCE_END_DEFAULT_M: f64 = 0.1;
/// Convergence test: an iteration at the final gate that moves the pose less than this has
/// converged (a small limit cycle of correspondences flipping between neighbours, within ten
/// times this after four iterations, also counts). Half a millimetre and 0.02 degree are far
/// below the laser's 1 cm noise; tighter values only turn limit cycles into failures.
pub const CONVERGENCE_TRANSLATION_DEFAULT_M: f64 = 5e-4;
pub const CONVERGENCE_ROTATION_DEFAULT_DEG: f64 = 0.02;
/// Quality test: a registration needs at least this many inlier correspondences (with fewer, at
/// least [`super::NOVEL_REGISTERED_MIN_INLIERS`], it passes if every other test does: see
/// `Slam::sound_but_sparse`).
pub const MIN_CORRESPONDENCES_DEFAULT: u32 = 30;
/// Quality test: inlier RMS residual at most this (the LMS 200's 1 cm noise gives about 1.5 cm).
pub const MAX_RMSE_DEFAULT_M: f64 = 0.05;
/// Quality test: a correction of the odometry prediction larger than this is implausible for one
/// 0.1 s tick (odometry drifts by 2 % of the distance travelled, at most 5 cm per tick).
pub const MAX_CORRECTION_DEFAULT_M: f64 = 0.3;
pub const MAX_CORRECTION_DEFAULT_DEG: f64 = 10.0;
/// Degeneracy test (after Zhang, Kaess and Singh, "On degeneracy of optimization-based state
/// estimation problems", ICRA 2016): a direction of the pose whose information (an eigenvalue of
/// the normal equations) is below this much per correspondence is not updated and stays at the
/// odometry prediction. Along a featureless corridor the noise in the wall normals alone gives
/// about 0.003; any wall across the view gives far more than 0.02.
pub const DEGENERATE_INFORMATION_DEFAULT: f64 = 0.02;

/// Radius of the neighbourhood of stored points that estimates a point's normal (and the anchor
/// its point-to-line residual passes through), for a laser with [`NORMAL_RADIUS_NOISE_REFERENCE_M`]
/// of range noise or less: three points at the 5 cm spacing either side.
pub const NORMAL_RADIUS_DEFAULT_M: f64 = 0.15;
/// ... and the range noise it is sized for (the LMS 200's 1 cm). A line fitted over a
/// neighbourhood tilts by about σ / radius, so a noisier laser gets a proportionally wider one
/// (`slam.normal_radius_m` unset: 0.15 m × max(1, `laser.range_noise_sigma_m` / 0.01 m)): with
/// 2 cm of range noise and the 15 cm radius the front end shortened a straight 100 m corridor
/// with a door recess every 7 m by 2.4–6.2 m within 80 m (five seeds, `closest`); with 30 cm it
/// erred by +0.15 to +0.64 m (three seeds), odometry-like. At 1 cm the 30 cm radius drifted the
/// heading more (0.25° against 0.18° at 80 m), so the radius is not widened for the default laser.
pub const NORMAL_RADIUS_NOISE_REFERENCE_M: f64 = 0.01;

/// The normal radius for a laser with `range_noise_sigma_m` of range noise (see
/// [`NORMAL_RADIUS_NOISE_REFERENCE_M`]).
pub fn normal_radius_for_range_noise(range_noise_sigma_m: f64) -> f64 {
    let ratio = range_noise_sigma_m / NORMAL_RADIUS_NOISE_REFERENCE_M;
    if ratio > 1.0 { NORMAL_RADIUS_DEFAULT_M * ratio } else { NORMAL_RADIUS_DEFAULT_M }
}

fn normal_radius_default() -> f64 {
    NORMAL_RADIUS_DEFAULT_M
}

/// A return that the minimum-distance rule leaves out is averaged into its nearest stored point's
/// line when it lies within this many σ of the laser's range noise of it (`slam.anchor_averaging_gate_m`
/// unset: 3 × `laser.range_noise_sigma_m`, 3 cm for the LMS 200), so that a line's anchor becomes
/// the mean of all its returns instead of the few of the scan that first mapped it (see
/// `PointMap::with_anchor_averaging`). Three σ take in nearly every return of the same wall and
/// leave out a door frame's or a corner's. Measured on `robustness.toml`'s 174 SLAM trials
/// (seeds 1–6, closest-rr): 119 → 129 meet all four of issue 10's targets, geometric mean of the
/// ATE ratio 0.87; a gate of 2 σ gave 60 and 5 σ 62 of the 87 trials of seeds 1–3, against 65 at
/// 3 σ and 61 without.
pub const ANCHOR_AVERAGING_GATE_SIGMAS: f64 = 3.0;

/// The anchor-averaging gate for a laser with `range_noise_sigma_m` of range noise (see
/// [`ANCHOR_AVERAGING_GATE_SIGMAS`]).
pub fn anchor_averaging_gate_for_range_noise(range_noise_sigma_m: f64) -> f64 {
    ANCHOR_AVERAGING_GATE_SIGMAS * range_noise_sigma_m
}

fn anchor_averaging_gate_default() -> f64 {
    anchor_averaging_gate_for_range_noise(NORMAL_RADIUS_NOISE_REFERENCE_M)
}

/// Effective σ of one scan-to-map residual in the ICP solve with the odometry prior: the laser's
/// 1 cm noise, the map points' own noise and the correlation between successive scans matched
/// against the same stored points (each scan is not independent evidence), hence three times the
/// 1.5 cm inlier RMS that registrations reach on the shipped worlds.
pub const SCAN_SIGMA_DEFAULT_M: f64 = 0.03;
/// Floor of the pose uncertainty relative to the map (σ), so that the prior never becomes
/// rigid: a tenth of a 5 cm cell in translation and 0.3° in heading, about the scatter of
/// successive registrations of one place (consecutive scans in the IPA offices jump by 0.1–0.3°
/// and a few millimetres). A looser floor makes the prior too weak to smooth that scatter, which
/// then goes into the map at each insertion and drifts the map by it: over 10 maps × 2 seeds
/// (the IPA offices, Freiburg101, willow_full, avz, hospital, four generated plans; `closest-rr`)
/// the former 1 cm / 0.5° gave a median ATE RMSE of 0.13 m, 0.5 cm / 0.3° 0.056 m (0.5 cm /
/// 0.2°: 0.074; 0.5 cm / 0.5°: 0.076; 1 cm / 0.2°: 0.14: the translation floor matters most).
/// The odometry-disagreement test works against the tighter covariance too: in those 20 trials
/// it refused 867 registrations (none with the former floor), which then kept the prediction.
pub const POSE_SIGMA_FLOOR_DEFAULT_M: f64 = 0.005;
pub const POSE_SIGMA_FLOOR_DEFAULT_DEG: f64 = 0.3;
/// A registered pose whose correction of the odometry prediction has a squared Mahalanobis
/// distance above this under the prediction's covariance disagrees with odometry beyond its noise
/// model: a wrong minimum (aliased structure, a shifted map). 25 is a 5σ excursion in one
/// direction; χ²₃ exceeds it with probability 1.5·10⁻⁵ for a correct registration.
pub const MAX_ODOMETRY_DISAGREEMENT_DEFAULT_CHI2: f64 = 25.0;

/// The odometry noise model the estimator assumes (σ per tick increment; the simulator's bias is
/// unknown to the robot and counted as noise): see `[odometry]` of `config/trial.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdometryModel {
    /// σ of the distance travelled, as a fraction of it.
    pub translation_sigma_frac: f64,
    /// σ of the heading change per metre travelled.
    pub rotation_sigma_rad_per_m: f64,
    /// σ of the heading change, as a fraction of it.
    pub rotation_sigma_frac: f64,
}

impl Default for OdometryModel {
    /// The drive's default noise, its bias counted as noise: √(2² + 1²) % of the distance,
    /// √(1² + 0.25²) °/m, 1 % of turns.
    fn default() -> Self {
        Self {
            translation_sigma_frac: 0.02f64.hypot(0.01),
            rotation_sigma_rad_per_m: 1.0f64.hypot(0.25).to_radians(),
            rotation_sigma_frac: 0.01,
        }
    }
}

/// The ICP scan-to-map registration and its map (Holz and Behnke, "Sancta simplicitas", ICRA 2010,
/// as summarised in Holz et al. 2010, sec. 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlamConfig {
    pub min_point_distance_m: f64,
    /// Neighbourhood radius of a stored point's normal (see [`NORMAL_RADIUS_DEFAULT_M`]).
    #[serde(default = "normal_radius_default")]
    pub normal_radius_m: f64,
    /// Returns within this of a stored line are averaged into it; 0: off (see
    /// [`ANCHOR_AVERAGING_GATE_SIGMAS`]).
    #[serde(default = "anchor_averaging_gate_default")]
    pub anchor_averaging_gate_m: f64,
    pub max_iterations: u32,
    pub correspondence_start_m: f64,
    pub correspondence_end_m: f64,
    pub convergence_translation_m: f64,
    pub convergence_rotation_rad: f64,
    pub min_correspondences: u32,
    pub max_rmse_m: f64,
    pub max_correction_m: f64,
    pub max_correction_rad: f64,
    pub degenerate_information: f64,
    /// Use the odometry prediction, with its propagated covariance, as a prior in the ICP solve
    /// (false: the plain ICP of Holz et al. 2010 with the degeneracy projection).
    pub odometry_prior: bool,
    /// Correct the prediction by the odometry's systematic error learnt online (see
    /// [`super::OdometryCalibration`]; on by default: README "SLAM" has the measurements).
    pub odometry_calibration: bool,
    pub scan_sigma_m: f64,
    pub pose_sigma_floor_m: f64,
    pub pose_sigma_floor_rad: f64,
    pub max_odometry_disagreement_chi2: f64,
    pub odometry_model: OdometryModel,
    /// The back end (`slam.loop_closure = false` switches it off).
    pub loop_closure: super::LoopClosureConfig,
    /// Weight of the prior that walls near the building's reference direction (modulo 90°) put
    /// on the heading, a term of the solve with the odometry prior (so unused without it); 0: off
    /// (see [`super::HeadingReference`]).
    #[serde(default = "heading_reference_weight_default")]
    pub heading_reference_weight: f64,
    /// The laser's range noise (σ), which bounds a straight wall's scatter in its scans (the
    /// heading reference's segments); set from `laser.range_noise_sigma_m`.
    #[serde(default = "range_noise_sigma_default")]
    pub range_noise_sigma_m: f64,
}

fn heading_reference_weight_default() -> f64 {
    super::HEADING_REFERENCE_WEIGHT_DEFAULT
}

fn range_noise_sigma_default() -> f64 {
    NORMAL_RADIUS_NOISE_REFERENCE_M
}

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            min_point_distance_m: MIN_POINT_DISTANCE_DEFAULT_M,
            normal_radius_m: NORMAL_RADIUS_DEFAULT_M,
            anchor_averaging_gate_m: anchor_averaging_gate_default(),
            max_iterations: MAX_ITERATIONS_DEFAULT,
            correspondence_start_m: CORRESPONDENCE_START_DEFAULT_M,
            correspondence_end_m: CORRESPONDENCE_END_DEFAULT_M,
            convergence_translation_m: CONVERGENCE_TRANSLATION_DEFAULT_M,
            convergence_rotation_rad: CONVERGENCE_ROTATION_DEFAULT_DEG.to_radians(),
            min_correspondences: MIN_CORRESPONDENCES_DEFAULT,
            max_rmse_m: MAX_RMSE_DEFAULT_M,
            max_correction_m: MAX_CORRECTION_DEFAULT_M,
            max_correction_rad: MAX_CORRECTION_DEFAULT_DEG.to_radians(),
            degenerate_information: DEGENERATE_INFORMATION_DEFAULT,
            odometry_prior: true,
            odometry_calibration: true,
            scan_sigma_m: SCAN_SIGMA_DEFAULT_M,
            pose_sigma_floor_m: POSE_SIGMA_FLOOR_DEFAULT_M,
            pose_sigma_floor_rad: POSE_SIGMA_FLOOR_DEFAULT_DEG.to_radians(),
            max_odometry_disagreement_chi2: MAX_ODOMETRY_DISAGREEMENT_DEFAULT_CHI2,
            odometry_model: OdometryModel::default(),
            loop_closure: super::LoopClosureConfig::default(),
            heading_reference_weight: super::HEADING_REFERENCE_WEIGHT_DEFAULT,
            range_noise_sigma_m: NORMAL_RADIUS_NOISE_REFERENCE_M,
        }
    }
}
