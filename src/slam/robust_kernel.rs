//! ICP's robust kernel: how much each correspondence weighs in the incremental registration.
//!
//! Equal weights let a few returns that fit the stored surface badly pull the pose: a pixel
//! staircase sampled at another phase than the stored wall, a corner, a low obstacle just in
//! front of a wall. Each such pull is small (a tenth of a degree), but it is mapped with the walls
//! first seen at that pose, and the next registrations match against those, so the heading does
//! a random walk with one step per stretch of newly mapped wall (issue 10: on `ipa_office_b` the
//! heading still drifted by 0.3° with perfect odometry and a noiseless laser).
//!
//! Each row is weighed by the Cauchy kernel `1 / (1 + (r / c)²)` of its residual, with three
//! rules that keep it from hurting where the scan says little:
//!
//! - **Only at the final gate, only with the odometry prior.** The wide early iterations keep
//!   their basin with plain least squares; the plain registration (loop-closure verification,
//!   two scans of one place) has no prior to lean on and keeps equal weights.
//! - **Residuals at the scan's own consensus.** The weights are those of the residuals at the
//!   pose the plain rows alone prefer (one Gauss-Newton step from the iteration's pose, its
//!   unconstrained directions left at zero), not at the iteration's pose: with the prior in the
//!   solve, a pose the prior holds back shifts every row by the same offset, and weighing that
//!   offset down would hand the pose to the prior (a 2 cm lateral move in a corridor was found
//!   as 0.9 cm). A rigid offset is no outlier.
//! - **The weak direction keeps its rows.** Where the plain rows constrain one translation
//!   direction with less than [`WEAK_DIRECTION_INFORMATION`] per inlier (a corridor, whose
//!   position along it rests on the few returns of a door frame or a niche), rows whose normal
//!   lies mostly along that direction keep weight 1: they are all there is, and weighing them
//!   down let the odometry's 1 % bias run on along the corridor.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// The kernel's scale `c` as a fraction of the final correspondence gate: 1 cm at the default
/// 0.1 m gate, about the laser's noise. Measured on the kernel's first form (weights at the
/// iteration's pose, no weak-direction rule; issue 10, the 87 SLAM trials of `robustness.toml`
/// seeds 1–3): median ATE 0.027 m with 0.1, 0.030 m with 0.2 and with 0.05, 0.036 m without it.
pub const ROBUST_KERNEL_GATE_FRACTION: f64 = 0.1;

/// A translation direction with less plain information than this per inlier is the scan's weak
/// direction (see the module docs): 2.5 times `slam.degenerate_information`'s default 0.02, so
/// that it covers corridors whose door frames lift them just above degenerate. Measured on the
/// generated corridors (`gen:corridor:1`–`4`, 8 seeds each, with the odometry calibration's
/// corridor rule): 21 of 32 trials within 0.05 m ATE RMSE and 0.15 m ATE max with this rule, 12 of
/// 32 with the kernel on every row, 22 of 32 without the kernel.
pub const WEAK_DIRECTION_INFORMATION: f64 = 0.05;

/// A row lies along the weak direction when the squared cosine between its normal and that
/// direction exceeds this (45°).
const WEAK_DIRECTION_COS2: f64 = 0.5;

/// One linearised residual: `r + jᵀ δ` for a pose step `δ` (x and y in metres, θ in radians).
#[derive(Debug, Clone, Copy)]
pub(super) struct Row {
    pub j: Vector3<f64>,
    pub r: f64,
}

/// The kernel of one iteration: its scale and the scan's weak direction, if any.
#[derive(Debug, Clone, Copy)]
pub(super) struct RobustKernel {
    scale_m2: f64,
    weak_direction: Option<Vector2<f64>>,
}

impl RobustKernel {
    /// The kernel at `gate_m`'s scale; `weak_direction` from [`weak_translation_direction`].
    pub fn new(gate_m: f64, weak_direction: Option<Vector2<f64>>) -> Self {
        let scale_m = ROBUST_KERNEL_GATE_FRACTION * gate_m;
        Self { scale_m2: scale_m * scale_m, weak_direction }
    }

    /// The weighted normal equations `(Σ w j jᵀ, Σ w j r)` of `rows`, each weight that of the
    /// row's residual after `consensus_step`.
    pub fn normal_equations(
        &self,
        rows: &[Row],
        consensus_step: Vector3<f64>,
    ) -> (Matrix3<f64>, Vector3<f64>) {
        let mut h = Matrix3::zeros();
        let mut g = Vector3::zeros();
        for row in rows {
            let w = self.weight(row, row.r + row.j.dot(&consensus_step));
            h += row.j * row.j.transpose() * w;
            g += row.j * row.r * w;
        }
        (h, g)
    }

    fn weight(&self, row: &Row, residual_m: f64) -> f64 {
        let along_weak = self.weak_direction.is_some_and(|v| {
            let c = row.j.x * v.x + row.j.y * v.y;
            c * c > WEAK_DIRECTION_COS2
        });
        if along_weak { 1.0 } else { 1.0 / (1.0 + residual_m * residual_m / self.scale_m2) }
    }
}

/// The least-constrained translation direction of the information `h` (unit, map frame), if it
/// has less than [`WEAK_DIRECTION_INFORMATION`] per inlier.
pub(super) fn weak_translation_direction(h: &Matrix3<f64>, inliers: u32) -> Option<Vector2<f64>> {
    if inliers == 0 {
        return None;
    }
    let t = Matrix2::new(h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
    let eigen = t.symmetric_eigen();
    let i = if eigen.eigenvalues[0] <= eigen.eigenvalues[1] { 0 } else { 1 };
    (eigen.eigenvalues[i] / f64::from(inliers) < WEAK_DIRECTION_INFORMATION)
        .then(|| Vector2::new(eigen.eigenvectors[(0, i)], eigen.eigenvectors[(1, i)]))
}
