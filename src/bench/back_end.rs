//! The SLAM back end's two costly steps, timed on synthetic inputs after their answers are
//! checked: one optimisation of a 1,500-node pose graph with 50 loop closures and of a 6,000-node
//! one with 200, the size of the largest map's graphs (issue 10's target: ≤ 20 ms on the largest
//! map), and one correlative match of a scan against an L-shaped room from
//! a guess 0.6 m and 12° off.

use super::BenchError;
use super::synthetic::{L_ROOM, large_graph, office_sized_graph, polygon, ray_cast, sample};
use crate::geometry::{Pose2, normalize_angle_rad};
use crate::slam::PoseGraph;
use crate::slam::{
    CorrelativeConfig, CorrelativeGrid, DurationSummary, PoseGraphConfig, SearchWindow, match_scan,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

/// What the back-end benchmark prints.
#[derive(Debug, Clone, Serialize)]
pub struct BackEndReport {
    pub pose_graph_nodes: usize,
    pub pose_graph_edges: usize,
    pub pose_graph_iterations: u32,
    /// One optimisation from the same (unoptimised) graph, over the repeats.
    pub pose_graph_optimize_ms: DurationSummary,
    /// The same for the graph of the largest map's size.
    pub office_graph_nodes: usize,
    pub office_graph_edges: usize,
    pub office_graph_iterations: u32,
    pub office_graph_optimize_ms: DurationSummary,
    pub correlative_reference_points: usize,
    pub correlative_scan_points: usize,
    pub correlative_candidates: u64,
    /// Building the matcher's grids from the reference points, once.
    pub correlative_grid_ms: f64,
    pub correlative_match_ms: DurationSummary,
}

/// Runs both steps `repeats` times each; fails if the graph does not converge with every loop
/// closure kept, or the match lands more than 3 cm / 1° from the true pose.
pub fn run_back_end(repeats: usize) -> Result<BackEndReport, BenchError> {
    let base = large_graph();
    let (iterations, pose_graph_optimize_ms) = time_optimization(&base, repeats)?;
    let office = office_sized_graph();
    let (office_iterations, office_graph_optimize_ms) = time_optimization(&office, repeats)?;

    let walls = polygon(&L_ROOM, 0.0);
    let config = CorrelativeConfig::default();
    let reference = sample(&walls);
    let t0 = Instant::now();
    let grid = CorrelativeGrid::new(&reference, &config)
        .map_err(|e| BenchError::WrongAnswer(format!("correlative grid: {e}")))?;
    let correlative_grid_ms = t0.elapsed().as_secs_f64() * 1e3;
    let truth = Pose2::new(1.5, 1.2, 0.4);
    let scan = ray_cast(&walls, truth, &mut ChaCha8Rng::seed_from_u64(3));
    let guess = Pose2::new(truth.x_m + 0.45, truth.y_m - 0.4, truth.theta_rad + 12f64.to_radians());
    let window = SearchWindow { half_x_m: 1.0, half_y_m: 1.0, half_theta_rad: 20f64.to_radians() };
    let mut times_ms = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let m = match_scan(&scan, &grid, guess, window, &config);
        times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        last = m;
    }
    let m = last.ok_or_else(|| BenchError::WrongAnswer("correlative match: no candidate".into()))?;
    let error_m = m.pose_in_map.position().distance_m(truth.position());
    let error_deg = normalize_angle_rad(m.pose_in_map.theta_rad - truth.theta_rad).abs().to_degrees();
    if error_m >= 0.03 || error_deg >= 1.0 {
        return Err(BenchError::WrongAnswer(format!("correlative match {m:?}: {error_m} m, {error_deg}°")));
    }
    Ok(BackEndReport {
        pose_graph_nodes: base.nodes().len(),
        pose_graph_edges: base.edges().len(),
        pose_graph_iterations: iterations,
        pose_graph_optimize_ms,
        office_graph_nodes: office.nodes().len(),
        office_graph_edges: office.edges().len(),
        office_graph_iterations: office_iterations,
        office_graph_optimize_ms,
        correlative_reference_points: reference.len(),
        correlative_scan_points: scan.len(),
        correlative_candidates: m.evaluated_candidates,
        correlative_grid_ms,
        correlative_match_ms: DurationSummary::of(&times_ms),
    })
}

/// Optimises copies of `base` `repeats` times; fails unless it converges with every loop
/// closure kept (the graphs are built from true closures). Returns the iterations and times.
fn time_optimization(base: &PoseGraph, repeats: usize) -> Result<(u32, DurationSummary), BenchError> {
    let mut times_ms = Vec::new();
    let mut report = None;
    for _ in 0..repeats.max(1) {
        let mut graph = base.clone();
        let t0 = Instant::now();
        let r = graph.optimize(&PoseGraphConfig::default());
        times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        report = Some(r);
    }
    let report = report.expect("at least one repeat");
    if !report.converged || report.loop_edge_weights.iter().any(|(_, w)| *w <= 0.5) {
        return Err(BenchError::WrongAnswer(format!(
            "pose graph of {} nodes: {report:?}",
            base.nodes().len()
        )));
    }
    Ok((report.iterations, DurationSummary::of(&times_ms)))
}
