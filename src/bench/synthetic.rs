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
    laps_graph(LapsGraph { laps: 5, closures: 50, closure_step: 24, turn_bias_rad: 0.002, settled: false })
}

/// Twenty laps of the same circle with 200 closures: 6,000 nodes, about the keyframes of the
/// largest map's trials (`ipa_office_g`: 4,900–6,800) and their closures' count (100–300), as a
/// trial's back end meets it: the poses before the last lap were settled by earlier
/// optimisations (the truth within 1 cm and 0.1°), the last lap is dead-reckoned (its heading
/// 8.6° off at its end) and closes onto the earlier ones.
pub(crate) fn office_sized_graph() -> PoseGraph {
    laps_graph(LapsGraph { laps: 20, closures: 200, closure_step: 28, turn_bias_rad: 0.0005, settled: true })
}

/// A graph of laps of a 150 m circle (300 nodes each, 10 cm steps), see [`laps_graph`].
struct LapsGraph {
    laps: usize,
    /// Closures between laps, the m-th into node `300 + m · closure_step + 5`.
    closures: usize,
    closure_step: usize,
    /// Heading drift of the odometry per step, on top of uniform noise.
    turn_bias_rad: f64,
    /// The nodes before the last lap start at the truth (plus noise), not dead-reckoned.
    settled: bool,
}

fn laps_graph(spec: LapsGraph) -> PoseGraph {
    let LapsGraph { laps, closures, closure_step, turn_bias_rad, settled } = spec;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let per_lap = 300;
    let radius_m = 150.0 / (2.0 * std::f64::consts::PI) * 0.1;
    let truth: Vec<Pose2> = (0..laps * per_lap)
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
        z.theta_rad += turn_bias_rad + rng.random_range(-0.002..0.002);
        estimate = if settled && k < (laps - 1) * per_lap {
            let t = truth[k];
            Pose2::new(
                t.x_m + rng.random_range(-0.01..0.01),
                t.y_m + rng.random_range(-0.01..0.01),
                t.theta_rad + rng.random_range(-0.1f64..0.1).to_radians(),
            )
        } else {
            estimate.compose(z)
        };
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
    for m in 0..closures {
        let to = per_lap + m * closure_step + 5;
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
