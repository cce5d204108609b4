use super::{PointMap, ScanPoints, SlamConfig, Surface};
use crate::geometry::{Pose2, WorldPoint, normalize_angle_rad};
use nalgebra::{Matrix3, Vector3};

/// Iterations at the final gate after which a small limit cycle counts as convergence.
const LIMIT_CYCLE_ITERATIONS: u32 = 4;
/// How much larger than the convergence thresholds such a limit cycle may be.
const LIMIT_CYCLE_SLACK: f64 = 10.0;

/// What one ICP registration found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpOutcome {
    pub pose_in_map: Pose2,
    /// Correspondences within the final gate at the final pose.
    pub inliers: u32,
    /// RMS of their residuals (point-to-line where the map point has a normal, else point-to-point).
    pub rmse_m: f64,
    pub iterations: u32,
    pub converged: bool,
}

/// Accumulates the normal equations of one Gauss-Newton step, or the residuals at a pose.
#[derive(Default)]
struct Normal {
    h: Matrix3<f64>,
    g: Vector3<f64>,
    inliers: u32,
    residual_sq: f64,
}

impl Normal {
    #[inline]
    fn add_row(&mut self, j: Vector3<f64>, r: f64) {
        self.h += j * j.transpose();
        self.g += j * r;
        self.residual_sq += r * r;
    }
}

/// The Gauss-Newton step restricted to the well-constrained directions: the normal equations
/// solved in the eigenbasis of `h`, directions whose eigenvalue is below `degenerate_information`
/// per correspondence left at zero. `None` if no direction is constrained.
fn solve_nondegenerate(acc: &Normal, degenerate_information: f64) -> Option<Vector3<f64>> {
    let eigen = acc.h.symmetric_eigen();
    let floor = degenerate_information * f64::from(acc.inliers);
    let mut step = Vector3::zeros();
    let mut constrained = false;
    for i in 0..3 {
        let lambda = eigen.eigenvalues[i];
        if lambda > floor && lambda > 0.0 {
            let v = eigen.eigenvectors.column(i);
            step -= v * (v.dot(&acc.g) / lambda);
            constrained = true;
        }
    }
    constrained.then_some(step)
}

/// Correspondences of `scan` at `pose` within `gate_m`, with the rows of the linearised
/// point-to-line (or point-to-point) residuals.
fn accumulate(scan: &ScanPoints, map: &PointMap, pose: Pose2, gate_m: f64) -> Normal {
    let (s, c) = pose.theta_rad.sin_cos();
    let gate2 = gate_m * gate_m;
    let mut acc = Normal::default();
    for p in &scan.points_in_robot {
        let q = WorldPoint::new(pose.x_m + c * p.x_m - s * p.y_m, pose.y_m + s * p.x_m + c * p.y_m);
        let Some(j) = map.nearest_refined(q) else { continue };
        let m = map.point(j);
        let (dx, dy) = (q.x_m - m.x_m, q.y_m - m.y_m);
        if dx * dx + dy * dy > gate2 {
            continue;
        }
        // d(q)/d(theta) for q = R(theta) p + t.
        let (rx, ry) = (-s * p.x_m - c * p.y_m, c * p.x_m - s * p.y_m);
        match map.surface(j) {
            Surface::Line([nx, ny], anchor) => {
                let r = nx * (q.x_m - anchor.x_m) + ny * (q.y_m - anchor.y_m);
                acc.add_row(Vector3::new(nx, ny, nx * rx + ny * ry), r);
            }
            Surface::Corner => {
                acc.add_row(Vector3::new(1.0, 0.0, rx), dx);
                acc.add_row(Vector3::new(0.0, 1.0, ry), dy);
            }
            Surface::Sparse => continue,
        }
        acc.inliers += 1;
    }
    acc
}

/// Registers `scan` (robot frame) against `map` by Gauss-Newton ICP from `prediction`: nearest
/// stored point as correspondence, rejected beyond a gate that halves per iteration from
/// `correspondence_start_m` to `correspondence_end_m`, directions the scan leaves unconstrained
/// held at the prediction (see [`solve_nondegenerate`]), converged when a step at the
/// final gate moves less than the convergence thresholds.
pub fn register(scan: &ScanPoints, map: &PointMap, prediction: Pose2, config: &SlamConfig) -> IcpOutcome {
    let mut pose = prediction;
    let mut gate_m = config.correspondence_start_m;
    let mut iterations = 0;
    let mut converged = false;
    let mut at_final_gate_for = 0;
    while iterations < config.max_iterations {
        iterations += 1;
        let acc = accumulate(scan, map, pose, gate_m);
        if acc.inliers < 3 {
            break;
        }
        let Some(step) = solve_nondegenerate(&acc, config.degenerate_information) else { break };
        pose = Pose2::new(pose.x_m + step.x, pose.y_m + step.y, normalize_angle_rad(pose.theta_rad + step.z));
        if gate_m <= config.correspondence_end_m {
            at_final_gate_for += 1;
            // Below the thresholds: converged. Correspondences that flip between two neighbours
            // make a limit cycle instead; one that stays within ten times the thresholds after
            // a few iterations is as good as converged.
            let slack = if at_final_gate_for >= LIMIT_CYCLE_ITERATIONS { LIMIT_CYCLE_SLACK } else { 1.0 };
            if step.x.hypot(step.y) < slack * config.convergence_translation_m
                && step.z.abs() < slack * config.convergence_rotation_rad
            {
                converged = true;
                break;
            }
        }
        gate_m = (gate_m * 0.5).max(config.correspondence_end_m);
    }
    let fin = accumulate(scan, map, pose, config.correspondence_end_m);
    let rows = fin.inliers.max(1) as f64;
    IcpOutcome {
        pose_in_map: pose,
        inliers: fin.inliers,
        rmse_m: (fin.residual_sq / rows).sqrt(),
        iterations,
        converged,
    }
}
