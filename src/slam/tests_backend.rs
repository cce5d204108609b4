//! Tests of the SLAM back end's building blocks: the pose graph and the correlative matcher.

use super::*;
use crate::bench::synthetic::{
    L_ROOM, large_graph, loop_information, odometry_information, polygon, ray_cast, sample,
};
use crate::geometry::{Pose2, WorldPoint};
use nalgebra::Matrix3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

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

#[test]
fn large_graph_converges() {
    let mut graph = large_graph();
    let report = graph.optimize(&PoseGraphConfig::default());
    assert!(report.converged, "{report:?}");
    assert!(report.loop_edge_weights.iter().all(|(_, w)| *w > 0.5), "{report:?}");
}

const SMALL_ROOM: [(f64, f64); 6] = [(0.0, 0.0), (4.0, 0.0), (4.0, 1.5), (2.0, 1.5), (2.0, 3.0), (0.0, 3.0)];

fn window(half_x_m: f64, half_y_m: f64, half_theta_deg: f64) -> SearchWindow {
    SearchWindow { half_x_m, half_y_m, half_theta_rad: half_theta_deg.to_radians() }
}

#[test]
fn correlative_match_recovers_a_far_guess() {
    let walls = polygon(&L_ROOM, 0.0);
    let config = CorrelativeConfig::default();
    let grid = CorrelativeGrid::new(&sample(&walls), &config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for truth in [Pose2::new(1.5, 1.2, 0.4), Pose2::new(1.5, 5.0, -1.2), Pose2::new(6.0, 1.5, 2.5)] {
        let scan = ray_cast(&walls, truth, &mut rng);
        let guess = Pose2::new(truth.x_m + 0.45, truth.y_m - 0.4, truth.theta_rad + 12f64.to_radians());
        let m = match_scan(&scan, &grid, guess, window(1.0, 1.0, 20.0), &config).unwrap();
        let error_m = m.pose_in_map.position().distance_m(truth.position());
        let error_deg = normalize_angle_rad(m.pose_in_map.theta_rad - truth.theta_rad).abs().to_degrees();
        assert!(error_m < 0.03 && error_deg < 1.0, "{truth:?}: {m:?}, {error_m} m, {error_deg} deg");
        assert!(m.score > 0.7, "{m:?}");
        assert!(m.second_best_score < 0.8 * m.score, "{m:?}");
    }
}

#[test]
fn correlative_match_flags_look_alike_rooms() {
    let truth = Pose2::new(1.0, 0.7, 0.3);
    let guess = Pose2 { x_m: truth.x_m + 2.5, ..truth };
    let config = CorrelativeConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let one = polygon(&SMALL_ROOM, 0.0);
    let scan = ray_cast(&one, truth, &mut rng);
    let unique = CorrelativeGrid::new(&sample(&one), &config).unwrap();
    let m = match_scan(&scan, &unique, guess, window(3.0, 0.5, 10.0), &config).unwrap();
    assert!(m.pose_in_map.position().distance_m(truth.position()) < 0.03, "{m:?}");
    assert!(m.second_best_score < 0.7 * m.score, "unique room: {m:?}");
    let mut twins = one.clone();
    twins.extend(polygon(&SMALL_ROOM, 5.0));
    let twin = CorrelativeGrid::new(&sample(&twins), &config).unwrap();
    let m = match_scan(&scan, &twin, guess, window(3.0, 0.5, 10.0), &config).unwrap();
    assert!(m.second_best_score > 0.95 * m.score, "twin rooms: {m:?}");
    // Ties go to the lowest index: the room at the lower x offset, the true one.
    assert!(m.pose_in_map.position().distance_m(truth.position()) < 0.03, "{m:?}");
}

#[test]
fn correlative_bad_inputs() {
    let config = CorrelativeConfig::default();
    assert_eq!(CorrelativeGrid::new(&[], &config).unwrap_err(), CorrelativeError::NoReferencePoints);
    let nan = [WorldPoint::new(f64::NAN, 0.0)];
    assert_eq!(CorrelativeGrid::new(&nan, &config).unwrap_err(), CorrelativeError::NoReferencePoints);
    let far = [WorldPoint::new(0.0, 0.0), WorldPoint::new(1e6, 1e6)];
    assert!(matches!(CorrelativeGrid::new(&far, &config), Err(CorrelativeError::GridTooLarge { .. })));
    let bad = CorrelativeConfig { resolution_m: 0.0, ..config };
    assert!(matches!(CorrelativeGrid::new(&far, &bad), Err(CorrelativeError::InvalidConfig(_))));
    let grid = CorrelativeGrid::new(&sample(&polygon(&SMALL_ROOM, 0.0)), &config).unwrap();
    let scan = [WorldPoint::new(1.0, 0.0)];
    assert!(match_scan(&[], &grid, Pose2::default(), window(1.0, 1.0, 5.0), &config).is_none());
    assert!(
        match_scan(&scan, &grid, Pose2::new(f64::NAN, 0.0, 0.0), window(1.0, 1.0, 5.0), &config).is_none()
    );
    assert!(match_scan(&scan, &grid, Pose2::default(), window(-1.0, 1.0, 5.0), &config).is_none());
    // Far outside the grid every score is zero: the lowest index wins, nothing panics.
    let m = match_scan(&scan, &grid, Pose2::new(1e9, 0.0, 0.0), window(0.2, 0.2, 1.0), &config).unwrap();
    assert_eq!(m.score, 0.0);
}
