//! Synthetic inputs of the SLAM back end, shared by its tests and `cargo bench`: a large pose
//! graph with loop closures, and the LMS 200 in polygonal rooms.

use crate::geometry::{Pose2, WorldPoint, normalize_angle_rad};
use crate::slam::{EdgeKind, PoseEdge, PoseGraph};
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Odometry information: translation σ 1 cm, heading σ 3 degrees per metre. Wheel odometry
/// drifts mostly in heading (Borenstein and Feng, UMBmark, 1996).
pub(crate) fn odometry_information() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(1e4, 1e4, 1.0 / 0.05f64.powi(2)))
}

/// Loop-closure information: σ 5 cm and 1 degree, what a scan match gives.
pub(crate) fn loop_information() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(400.0, 400.0, 1.0 / 0.0175f64.powi(2)))
}

/// Five laps of a 150 m circle (1,500 nodes, 10 cm steps) with noisy odometry and 50 closures
/// between laps.
pub(crate) fn large_graph() -> PoseGraph {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let per_lap = 300;
    let radius_m = 150.0 / (2.0 * std::f64::consts::PI) * 0.1;
    let truth: Vec<Pose2> = (0..5 * per_lap)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / per_lap as f64;
            Pose2::new(radius_m * a.sin(), radius_m * (1.0 - a.cos()), normalize_angle_rad(a))
        })
        .collect();
    let mut graph = PoseGraph::new();
    let mut estimate = truth[0];
    graph.add_node(estimate);
    for k in 1..truth.len() {
        let mut z = truth[k - 1].between(truth[k]);
        z.x_m += rng.random_range(-0.002..0.002);
        z.theta_rad += 0.002 + rng.random_range(-0.002..0.002);
        estimate = estimate.compose(z);
        graph.add_node(estimate);
        let kind = EdgeKind::Odometry;
        graph
            .add_edge(PoseEdge {
                from: k - 1,
                to: k,
                measurement: z,
                information: odometry_information(),
                kind,
            })
            .expect("a synthetic odometry edge is valid");
    }
    for m in 0..50 {
        let to = per_lap + m * 24 + 5;
        let from = to - per_lap * (1 + m % 4).min(to / per_lap);
        let measurement = truth[from].between(truth[to]);
        let kind = EdgeKind::LoopClosure;
        let edge = PoseEdge { from, to, measurement, information: loop_information(), kind };
        graph.add_edge(edge).expect("a synthetic loop edge is valid");
    }
    graph
}

pub(crate) type Segment = (WorldPoint, WorldPoint);

/// The closed polygon through `corners`, shifted by `dx_m`.
pub(crate) fn polygon(corners: &[(f64, f64)], dx_m: f64) -> Vec<Segment> {
    let p = |i: usize| WorldPoint::new(corners[i % corners.len()].0 + dx_m, corners[i % corners.len()].1);
    (0..corners.len()).map(|i| (p(i), p(i + 1))).collect()
}

/// Points every 1 cm along the segments.
pub(crate) fn sample(segments: &[Segment]) -> Vec<WorldPoint> {
    let mut points = Vec::new();
    for (a, b) in segments {
        let n = (a.distance_m(*b) / 0.01).ceil() as usize;
        for k in 0..n {
            let t = k as f64 / n as f64;
            points.push(WorldPoint::new(a.x_m + t * (b.x_m - a.x_m), a.y_m + t * (b.y_m - a.y_m)));
        }
    }
    points
}

/// The LMS 200 at `pose`: 181 beams over 180 degrees, 8 m, returns in the robot frame, with 1 cm
/// of uniform noise on the range.
pub(crate) fn ray_cast(segments: &[Segment], pose: Pose2, rng: &mut ChaCha8Rng) -> Vec<WorldPoint> {
    let mut scan = Vec::new();
    for beam in 0..181 {
        let bearing = (beam as f64 - 90.0).to_radians();
        let (s, c) = (pose.theta_rad + bearing).sin_cos();
        let mut nearest = f64::INFINITY;
        for (a, b) in segments {
            // pose + t (c, s) = a + u (b − a)
            let (ex, ey) = (b.x_m - a.x_m, b.y_m - a.y_m);
            let det = -c * ey + s * ex;
            if det.abs() < 1e-12 {
                continue;
            }
            let (wx, wy) = (a.x_m - pose.x_m, a.y_m - pose.y_m);
            let t = (-wx * ey + wy * ex) / det;
            let u = (c * wy - s * wx) / det;
            if t > 0.0 && (0.0..=1.0).contains(&u) {
                nearest = nearest.min(t);
            }
        }
        if nearest < 8.0 {
            let r = nearest + rng.random_range(-0.01..0.01);
            scan.push(WorldPoint::new(r * bearing.cos(), r * bearing.sin()));
        }
    }
    scan
}

pub(crate) const L_ROOM: [(f64, f64); 6] =
    [(0.0, 0.0), (8.0, 0.0), (8.0, 3.0), (3.0, 3.0), (3.0, 7.0), (0.0, 7.0)];
