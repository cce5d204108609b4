//! Point-to-line ICP of a scan against the point map (Holz et al. 2010, sec. 2.1): [`register`] from the
//! odometry prediction, [`register_with_prior`] with the prediction's information as a [`PosePrior`]; each
//! gives an [`IcpOutcome`].

use super::robust_kernel::{RobustKernel, Row, weak_translation_direction};
use super::{PointMap, ScanPoints, SlamConfig, Surface};
use crate::geometry::{Pose2, WorldPoint, normalize_angle_rad};
use nalgebra::{Matrix3, Vector3};

/// Iterations at the final gate after which a small limit cycle counts as convergence.
const LIMIT_CYCLE_ITERATIONS: u32 = 4;
/// How much larger than the convergence thresholds such a limit cycle may be.
const LIMIT_CYCLE_SLACK: f64 = 10.0;

/// A return whose nearest stored point on a line-like surface is farther along that surface than
/// this many point spacings (the map's minimum point distance) lies beyond the mapped part of it.
/// Along a mapped wall the nearest stored point is within one spacing (plus the half cell of the
/// nearest-point lookup); 1.5 spacings leaves room for both.
const BEYOND_SURFACE_SPACINGS: f64 = 1.5;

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
    /// Information of the scan's correspondences about the pose at the final gate and pose,
    /// per unit residual weight (`Σ w j jᵀ`, each row `j` weighed by its robust kernel weight `w`,
    /// see [`crate::slam::ROBUST_KERNEL_GATE_FRACTION`]; x and y in metres, θ in radians);
    /// multiply by `1 / scan_sigma_m²` for the information in the estimator's units.
    pub scan_information: Matrix3<f64>,
}

/// What the estimator knows about the pose before the scan: the odometry prediction and its
/// information (the inverse of its covariance, x and y in metres, θ in radians, map frame).
/// With a prior, ICP minimises the scan's weighted residuals plus the prior's Mahalanobis term,
/// so a direction the scan barely constrains (along a corridor) follows the odometry instead of
/// snapping back onto what is already mapped (the maximum a posteriori estimate of the pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePrior {
    pub pose_in_map: Pose2,
    pub information: Matrix3<f64>,
    /// Weight of one unit of scan residual: `1 / scan_sigma_m²`.
    pub scan_weight: f64,
    /// The building's wall directions' say on the heading (see [`super::HeadingReference`]),
    /// weighted like the scan's residuals.
    pub heading: Option<super::HeadingPrior>,
}

/// Accumulates the normal equations of one Gauss-Newton step, or the residuals at a pose.
#[derive(Default)]
struct Normal {
    h: Matrix3<f64>,
    g: Vector3<f64>,
    inliers: u32,
    /// Σ r² of the rows, unweighted (the inlier RMS the quality test reads).
    residual_sq: f64,
    /// Σ j jᵀ of the rows, unweighted (the weak direction of the next iteration's kernel).
    h_plain: Matrix3<f64>,
}

impl Normal {
    #[inline]
    fn add_row(&mut self, j: Vector3<f64>, r: f64) {
        self.h += j * j.transpose();
        self.g += j * r;
        self.residual_sq += r * r;
    }
}

/// The rows of one iteration: summed with equal weights, and kept for the kernel when it is on.
struct RowSink<'a> {
    acc: Normal,
    rows: Option<&'a mut Vec<Row>>,
}

impl RowSink<'_> {
    #[inline]
    fn add_row(&mut self, j: Vector3<f64>, r: f64) {
        self.acc.add_row(j, r);
        if let Some(rows) = self.rows.as_deref_mut() {
            rows.push(Row { j, r });
        }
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

/// The Gauss-Newton step of the scan's normal equations combined with the prior's.
fn solve_with_prior(acc: &Normal, pose: Pose2, prior: &PosePrior) -> Option<Vector3<f64>> {
    let delta = Vector3::new(
        pose.x_m - prior.pose_in_map.x_m,
        pose.y_m - prior.pose_in_map.y_m,
        normalize_angle_rad(pose.theta_rad - prior.pose_in_map.theta_rad),
    );
    let mut h = acc.h * prior.scan_weight + prior.information;
    let mut g = acc.g * prior.scan_weight + prior.information * delta;
    if let Some(heading) = prior.heading {
        let w = heading.information * prior.scan_weight;
        h[(2, 2)] += w;
        g[2] += w * normalize_angle_rad(pose.theta_rad - heading.heading_rad);
    }
    let step = h.cholesky()?.solve(&g);
    (step.iter().all(|v| v.is_finite())).then_some(-step)
}

/// Correspondences of `scan` at `pose` within `gate_m`, with the rows of the linearised
/// point-to-line (or point-to-point) residuals; with a `kernel`, weighed by it (`rows` is its
/// scratch space).
fn accumulate(
    scan: &ScanPoints,
    map: &PointMap,
    pose: Pose2,
    (gate_m, beyond_m): (f64, f64),
    kernel: Option<(RobustKernel, &mut Vec<Row>, f64)>,
) -> Normal {
    let (s, c) = pose.theta_rad.sin_cos();
    let gate2 = gate_m * gate_m;
    let (kernel, rows, degenerate_information) = match kernel {
        Some((k, rows, d)) => {
            rows.clear();
            (Some(k), Some(rows), d)
        }
        None => (None, None, 0.0),
    };
    let mut acc = RowSink { acc: Normal::default(), rows };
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
        // The direction from the scan point towards the sensor: a map point seen from the other
        // side of its surface (the far face of a thin wall or a door jamb) is no correspondence,
        // however near: matching it would pull new returns back onto what is already mapped.
        let (vx, vy) = (pose.x_m - q.x_m, pose.y_m - q.y_m);
        let [wx, wy] = map.view(j);
        let surface = map.surface(j);
        let seen_side = match surface {
            Surface::Line([nx, ny], _) => (nx * vx + ny * vy) * (nx * wx + ny * wy) >= 0.0,
            // A corner (a wall's end): seen from the same half-plane as when it was stored.
            _ => vx * wx + vy * wy >= 0.0,
        };
        if !seen_side {
            continue;
        }
        match surface {
            // A return farther along the surface from its nearest stored point than the map's
            // point spacing allows lies beyond the mapped end of that surface (new wall ahead of
            // the robot): matching it to the end would pull the scan back onto the mapped part.
            Surface::Line([nx, ny], _) if (ny * dx - nx * dy).abs() > beyond_m => continue,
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
        acc.acc.inliers += 1;
    }
    let RowSink { mut acc, rows } = acc;
    acc.h_plain = acc.h;
    if let (Some(kernel), Some(rows)) = (kernel, rows) {
        let consensus_step = solve_nondegenerate(&acc, degenerate_information).unwrap_or_else(Vector3::zeros);
        (acc.h, acc.g) = kernel.normal_equations(rows, consensus_step);
    }
    acc
}

/// Registers `scan` (robot frame) against `map` by Gauss-Newton ICP from `prediction`: nearest
/// stored point as correspondence, rejected beyond a gate that halves per iteration from
/// `correspondence_start_m` to `correspondence_end_m`, directions the scan leaves unconstrained
/// held at the prediction (see `solve_nondegenerate`), converged when a step at the
/// final gate moves less than the convergence thresholds.
pub fn register(scan: &ScanPoints, map: &PointMap, prediction: Pose2, config: &SlamConfig) -> IcpOutcome {
    register_with_prior(scan, map, prediction, None, config)
}

/// [`register`] with the odometry prediction's information as a prior (see [`PosePrior`]), the
/// rows at the final gate weighed by the robust kernel (`src/slam/robust_kernel.rs`, see
/// [`crate::slam::ROBUST_KERNEL_GATE_FRACTION`]); with `None`, directions the scan leaves
/// unconstrained are held at the prediction instead, and every row weighs the same.
pub fn register_with_prior(
    scan: &ScanPoints,
    map: &PointMap,
    prediction: Pose2,
    prior: Option<&PosePrior>,
    config: &SlamConfig,
) -> IcpOutcome {
    let mut pose = prediction;
    // The beyond-the-mapped-end test serves the incremental registration, whose map ends where
    // the robot has not been yet; the plain registration (against a submap, or two scans of one
    // place) keeps every correspondence within the gate, where the test only makes the
    // correspondence set flip between iterations.
    let beyond_m =
        if prior.is_some() { BEYOND_SURFACE_SPACINGS * map.min_distance_m() } else { f64::INFINITY };
    let end_m = config.correspondence_end_m;
    // The robust kernel's rows (see `super::robust_kernel`: at the final gate, with a prior).
    let mut rows = Vec::with_capacity(if prior.is_some() { 2 * scan.points_in_robot.len() } else { 0 });
    // The previous iteration's plain information and inliers: the kernel's weak direction is
    // found from them only when a kernel is built (at the final gate).
    let mut previous_plain: Option<(Matrix3<f64>, u32)> = None;
    let weak_direction = |plain: Option<(Matrix3<f64>, u32)>| {
        plain.and_then(|(h, inliers)| weak_translation_direction(&h, inliers))
    };
    let mut gate_m = config.correspondence_start_m;
    let mut iterations = 0;
    let mut converged = false;
    let mut at_final_gate_for = 0;
    while iterations < config.max_iterations {
        iterations += 1;
        let kernel = (prior.is_some() && gate_m <= end_m).then(|| {
            (
                RobustKernel::new(gate_m, weak_direction(previous_plain)),
                &mut rows,
                config.degenerate_information,
            )
        });
        let acc = accumulate(scan, map, pose, (gate_m, beyond_m), kernel);
        previous_plain = Some((acc.h_plain, acc.inliers));
        if acc.inliers < 3 {
            break;
        }
        let step = match prior {
            Some(prior) => solve_with_prior(&acc, pose, prior),
            None => solve_nondegenerate(&acc, config.degenerate_information),
        };
        let Some(step) = step else { break };
        pose = Pose2::new(pose.x_m + step.x, pose.y_m + step.y, normalize_angle_rad(pose.theta_rad + step.z));
        if gate_m <= end_m {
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
        gate_m = (gate_m * 0.5).max(end_m);
    }
    let kernel = prior.is_some().then(|| {
        (RobustKernel::new(end_m, weak_direction(previous_plain)), &mut rows, config.degenerate_information)
    });
    let fin = accumulate(scan, map, pose, (end_m, beyond_m), kernel);
    let rows = fin.inliers.max(1) as f64;
    IcpOutcome {
        pose_in_map: pose,
        inliers: fin.inliers,
        rmse_m: (fin.residual_sq / rows).sqrt(),
        iterations,
        converged,
        scan_information: fin.h,
    }
}

/// The smallest eigenvalue of the scan's information per inlier: how well the worst-constrained
/// direction of the pose is observed (a fraction of one correspondence's full information; 0 in
/// a featureless corridor, about 0.3 or more where walls cross the view). `None` without inliers.
pub fn information_per_inlier_min(outcome: &IcpOutcome) -> Option<f64> {
    if outcome.inliers == 0 {
        return None;
    }
    let h = outcome.scan_information;
    // Translation and rotation have different units: judge translation alone, where a
    // corridor is degenerate (rotation is constrained by any wall).
    let t = nalgebra::Matrix2::new(h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
    let e = t.symmetric_eigenvalues();
    Some(e.min() / f64::from(outcome.inliers))
}
