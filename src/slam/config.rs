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
/// Quality test: a registration needs at least this many inlier correspondences.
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

/// The ICP scan-to-map registration and its map (Holz and Behnke, "Sancta simplicitas", ICRA 2010,
/// as summarised in Holz et al. 2010, sec. 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlamConfig {
    pub min_point_distance_m: f64,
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
}

impl Default for SlamConfig {
    fn default() -> Self {
        Self {
            min_point_distance_m: MIN_POINT_DISTANCE_DEFAULT_M,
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
        }
    }
}
