//! Tests of the SLAM back end's building blocks: the pose graph and the correlative matcher.

use super::*;
use crate::geometry::{Pose2, WorldPoint};
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

/// Odometry information: translation σ 1 cm, heading σ 3 degrees per metre. Wheel odometry
/// drifts mostly in heading (Borenstein and Feng, UMBmark, 1996).
fn odometry_information() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(1e4, 1e4, 1.0 / 0.05f64.powi(2)))
}

/// Loop-closure information: σ 5 cm and 1 degree, what a scan match gives.
fn loop_information() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(400.0, 400.0, 1.0 / 0.0175f64.powi(2)))
}

/// The square loop: node k at k metres along the perimeter of a 10 m square, heading along its
/// side (a corner node already turned).
fn square_truth() -> Vec<Pose2> {
    (0..40)
        .map(|k| {
            let side = k / 10;
            let along = (k % 10) as f64;
            let (x, y) = match side {
                0 => (along, 0.0),
                1 => (10.0, along),
                2 => (10.0 - along, 10.0),
                _ => (0.0, 10.0 - along),
            };
            Pose2::new(x, y, normalize_angle_rad(side as f64 * FRAC_PI_2))
        })
        .collect()
}

/// The square with odometry biased by 0.6 degrees per step, dead-reckoned initial poses, and
/// one correct loop edge from the last node to the first.
fn square_graph(truth: &[Pose2]) -> PoseGraph {
    let mut graph = PoseGraph::new();
    let mut pose = graph.add_node(truth[0]);
    let mut estimate = truth[0];
    for k in 1..truth.len() {
        let mut z = truth[k - 1].between(truth[k]);
        z.theta_rad += 0.6f64.to_radians();
        estimate = estimate.compose(z);
        let next = graph.add_node(estimate);
        let edge = PoseEdge {
            from: pose,
            to: next,
            measurement: z,
            information: odometry_information(),
            kind: EdgeKind::Odometry,
        };
        graph.add_edge(edge).unwrap();
        pose = next;
    }
    let last = truth.len() - 1;
    graph
        .add_edge(PoseEdge {
            from: last,
            to: 0,
            measurement: truth[last].between(truth[0]),
            information: loop_information(),
            kind: EdgeKind::LoopClosure,
        })
        .unwrap();
    graph
}

fn max_error_m(graph: &PoseGraph, truth: &[Pose2]) -> f64 {
    graph.nodes().iter().zip(truth).map(|(p, t)| p.position().distance_m(t.position())).fold(0.0, f64::max)
}

#[test]
fn square_loop_closes_to_truth() {
    let truth = square_truth();
    let mut graph = square_graph(&truth);
    assert!(max_error_m(&graph, &truth) > 1.0, "the odometry must drift by more than 1 m");
    let first = graph.nodes()[0];
    let report = graph.optimize(&PoseGraphConfig::default());
    let error = max_error_m(&graph, &truth);
    assert!(report.converged, "{report:?}");
    assert!(error < 0.02, "max error {error} m, {report:?}");
    assert!(report.final_chi2 < report.initial_chi2);
    assert_eq!(report.loop_edge_weights.len(), 1);
    assert!(report.loop_edge_weights[0].1 > 0.9, "{report:?}");
    assert_eq!(graph.nodes()[0], first);
}

#[test]
fn wrong_loop_closure_is_rejected() {
    let truth = square_truth();
    let mut graph = square_graph(&truth);
    // Nodes 20 and 25 lie 5 m apart; the closure claims they coincide.
    graph
        .add_edge(PoseEdge {
            from: 20,
            to: 25,
            measurement: Pose2::default(),
            information: loop_information(),
            kind: EdgeKind::LoopClosure,
        })
        .unwrap();
    let first = graph.nodes()[0];
    let report = graph.optimize(&PoseGraphConfig::default());
    let error = max_error_m(&graph, &truth);
    assert!(error < 0.05, "max error {error} m, {report:?}");
    let wrong = report.loop_edge_weights.iter().find(|(e, _)| *e == graph.edges().len() - 1).unwrap();
    assert!(wrong.1 < 0.1, "{report:?}");
    let right = report.loop_edge_weights.iter().find(|(e, _)| *e == graph.edges().len() - 2).unwrap();
    assert!(right.1 > 0.9, "{report:?}");
    assert_eq!(graph.nodes()[0], first);
}

#[test]
fn optimisation_is_bit_identical_across_runs() {
    let truth = square_truth();
    let run = || {
        let mut graph = square_graph(&truth);
        graph
            .add_edge(PoseEdge {
                from: 20,
                to: 25,
                measurement: Pose2::default(),
                information: loop_information(),
                kind: EdgeKind::LoopClosure,
            })
            .unwrap();
        let report = graph.optimize(&PoseGraphConfig::default());
        let bits: Vec<[u64; 3]> =
            graph.nodes().iter().map(|p| [p.x_m.to_bits(), p.y_m.to_bits(), p.theta_rad.to_bits()]).collect();
        (bits, report.final_chi2.to_bits(), report.iterations)
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_edges_give_typed_errors() {
    let mut graph = PoseGraph::new();
    graph.add_node(Pose2::default());
    graph.add_node(Pose2::new(1.0, 0.0, 0.0));
    let good = PoseEdge {
        from: 0,
        to: 1,
        measurement: Pose2::new(1.0, 0.0, 0.0),
        information: Matrix3::identity(),
        kind: EdgeKind::Odometry,
    };
    assert_eq!(
        graph.add_edge(PoseEdge { to: 2, ..good }),
        Err(PoseGraphError::UnknownNode { index: 2, node_count: 2 })
    );
    assert_eq!(graph.add_edge(PoseEdge { to: 0, ..good }), Err(PoseGraphError::SelfLoop(0)));
    let nan = Pose2::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        graph.add_edge(PoseEdge { measurement: nan, ..good }),
        Err(PoseGraphError::NonFiniteMeasurement(_))
    ));
    let mut info = Matrix3::identity();
    info[(0, 1)] = 0.5;
    assert_eq!(
        graph.add_edge(PoseEdge { information: info, ..good }),
        Err(PoseGraphError::AsymmetricInformation)
    );
    info[(0, 1)] = f64::INFINITY;
    assert_eq!(
        graph.add_edge(PoseEdge { information: info, ..good }),
        Err(PoseGraphError::NonFiniteInformation)
    );
    let negative = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, 1.0));
    assert!(matches!(
        graph.add_edge(PoseEdge { information: negative, ..good }),
        Err(PoseGraphError::IndefiniteInformation(_))
    ));
    assert!(graph.edges().is_empty());
    assert_eq!(graph.add_edge(good), Ok(()));
    // A zero (semi-definite) information and an unconstrained node do not break the solve.
    graph.add_node(Pose2::new(5.0, 5.0, 0.0));
    assert_eq!(graph.add_edge(PoseEdge { from: 1, to: 2, information: Matrix3::zeros(), ..good }), Ok(()));
    let report = graph.optimize(&PoseGraphConfig::default());
    assert!(graph.nodes().iter().all(|p| p.is_finite()), "{report:?}");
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
            .unwrap();
    }
    for m in 0..50 {
        let to = per_lap + m * 24 + 5;
        let from = to - per_lap * (1 + m % 4).min(to / per_lap);
        let measurement = truth[from].between(truth[to]);
        let kind = EdgeKind::LoopClosure;
        graph.add_edge(PoseEdge { from, to, measurement, information: loop_information(), kind }).unwrap();
    }
    graph
}

/// Timing: `cargo test --release --no-default-features --lib slam::tests_backend -- --ignored --nocapture`.
#[test]
#[ignore]
fn time_large_graph() {
    let base = large_graph();
    let mut times_ms = Vec::new();
    let mut last = None;
    for _ in 0..11 {
        let mut graph = base.clone();
        let t0 = std::time::Instant::now();
        let report = graph.optimize(&PoseGraphConfig::default());
        times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        last = Some(report);
    }
    let summary = DurationSummary::of(&times_ms);
    let report = last.unwrap();
    println!(
        "pose graph 1500 nodes: {summary:?}, iterations {}, converged {}",
        report.iterations, report.converged
    );
    println!("chi2 {} -> {}", report.initial_chi2, report.final_chi2);
}

#[test]
fn large_graph_converges() {
    let mut graph = large_graph();
    let report = graph.optimize(&PoseGraphConfig::default());
    assert!(report.converged, "{report:?}");
    assert!(report.loop_edge_weights.iter().all(|(_, w)| *w > 0.5), "{report:?}");
}

#[allow(dead_code)]
fn unused(_: WorldPoint) {}
