//! The SLAM back end: keyframes from the incremental front end, loop closures between a keyframe
//! and the submap of an earlier visit, and a pose graph over the keyframes (beyond the paper's
//! incremental SLAM; the structure of Cartographer's and slam_toolbox's back ends).
//!
//! - **Keyframes**: an accepted registration that moved [`KEYFRAME_DISTANCE_M`] or turned
//!   [`KEYFRAME_ROTATION_DEG`] from the last keyframe becomes one: its pose, its scan (robot
//!   frame), and an odometry edge from the previous keyframe (the front end's relative pose).
//! - **Candidates**: every [`LoopClosureConfig::check_every_m`] of travel, the nearest earlier
//!   keyframe within the search radius that is at least `min_travel_m` of path behind.
//! - **Verification**: the scan against the submap of that keyframe's neighbours, first by the
//!   correlative matcher over a search window (so a far-off estimate is found, not only a local
//!   minimum), rejected if its best score is low or a distinct pose scores nearly as well
//!   (aliasing: identical rooms), then refined by ICP with a strict quality test.
//! - **Optimisation**: the pose graph with a robust kernel on loop edges (annealed dynamic
//!   covariance scaling, see [`super::PoseGraph`]), so that a wrong closure that passed every
//!   test is switched off instead of bending the map. A closure whose final weight is low counts
//!   as rejected.
//! - **Rebase**: every insertion the front end made is attached to the keyframe before it; after
//!   an optimisation that moved it, its corrected pose is handed to the caller, which rebuilds the
//!   point cloud and sends the moves to every map replica.

use super::{
    CorrelativeConfig, CorrelativeGrid, EdgeKind, PointMap, PoseEdge, PoseGraph, PoseGraphConfig, ScanPoints,
    SearchWindow, SlamConfig, match_scan, register,
};
use crate::geometry::{Pose2, WorldPoint, normalize_angle_rad};
use crate::grid::GridGeometry;
use crate::message::{Scan, Tick};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

/// A new keyframe after this much travel since the last one (a fifth of the laser's 181-beam
/// spacing at 8 m, and the scan-matching literature's usual 0.2–0.5 m).
pub const KEYFRAME_DISTANCE_M: f64 = 0.3;
/// ... or this much turning.
pub const KEYFRAME_ROTATION_DEG: f64 = 15.0;
/// Loop closures are looked for every this much travel (each look costs a correlative match).
pub const LOOP_CHECK_EVERY_DEFAULT_M: f64 = 1.0;
/// A candidate keyframe must lie within this distance of the current estimate.
pub const LOOP_SEARCH_RADIUS_DEFAULT_M: f64 = 2.0;
/// ... and at least this much path behind the robot (nearer ones are the front end's business).
pub const LOOP_MIN_TRAVEL_DEFAULT_M: f64 = 8.0;
/// The correlative search window, half-widths: the drift a loop of a few tens of metres gathers
/// at 1–2 % odometry error, after the front end's corrections.
pub const LOOP_SEARCH_HALF_WIDTH_DEFAULT_M: f64 = 0.6;
pub const LOOP_SEARCH_HALF_ANGLE_DEFAULT_DEG: f64 = 10.0;
/// Verification: the correlative match's mean likelihood at least this (half the scan's points
/// on the submap's surfaces at the 5 cm likelihood width)...
pub const LOOP_MIN_SCORE_DEFAULT: f64 = 0.5;
/// ... and a distinct pose's score at most this fraction of the best (else aliased).
pub const LOOP_MAX_AMBIGUITY_DEFAULT: f64 = 0.85;
/// Verification by ICP from the correlative pose: at least this fraction of the scan's points
/// are inliers, with an inlier RMS of at most [`LOOP_MAX_RMSE_M`].
pub const LOOP_MIN_INLIER_FRACTION: f64 = 0.5;
pub const LOOP_MAX_RMSE_M: f64 = 0.03;
/// Keyframes on each side of the candidate whose scans form its submap.
pub const SUBMAP_HALF_KEYFRAMES: usize = 6;
/// A loop closure whose robust-kernel weight ends below this after optimisation was rejected.
pub const LOOP_MIN_WEIGHT: f64 = 0.5;
/// σ of an odometry edge between consecutive keyframes (the front end's registered relative
/// pose): a base plus a fraction of the distance. Of the order of the front end's relative error
/// over a keyframe's 0.3 m (RPE over 1 m is about 1 cm on the office maps; heading changes
/// between neighbouring registrations agree to a few hundredths of a degree): edges four times
/// as loose as this (issue 10's first back end) let one slightly wrong corridor closure bend the
/// ring of `gen:loop:1` locally (optimised ATE 0.05 m against 0.018 m without closures, with the
/// odometry calibration on), where with these the robust kernel switches it off.
pub const ODOMETRY_EDGE_SIGMA_BASE_M: f64 = 0.005;
pub const ODOMETRY_EDGE_SIGMA_FRAC: f64 = 0.01;
pub const ODOMETRY_EDGE_SIGMA_BASE_DEG: f64 = 0.05;
pub const ODOMETRY_EDGE_SIGMA_DEG_PER_M: f64 = 0.1;
/// A verified loop-closure edge's information is the verifying ICP's: the scan's residual
/// information at this σ per residual (as the front end's `scan_sigma_m`), so a closure in a
/// corridor constrains across it and hardly along it. It is capped at the information of this
/// σ in the best direction: no closure is trusted more than the map's own resolution allows.
pub const LOOP_EDGE_SCAN_SIGMA_M: f64 = 0.03;
pub const LOOP_EDGE_SIGMA_MIN_M: f64 = 0.01;
/// Insertions whose corrected pose moved less than this are not rebased (the map's cells are
/// 5 cm: a millimetre changes no beam's cells in practice, and resending it costs every replica).
pub const REBASE_MIN_SHIFT_M: f64 = 0.01;
pub const REBASE_MIN_TURN_DEG: f64 = 0.25;
/// A verified closure that agrees with the current estimates within this (the measured pose of
/// the current keyframe against its estimate) joins the graph without an optimisation: it would
/// move nothing a 5 cm grid shows, and each optimisation costs a point-cloud rebuild and a rebase
/// of every replica. The next closure that disagrees optimises with it.
pub const LOOP_CONSISTENT_SHIFT_M: f64 = 0.02;
pub const LOOP_CONSISTENT_TURN_DEG: f64 = 0.3;

/// The back end's settings (`[slam]` keys `loop_closure`, `loop_*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopClosureConfig {
    pub enabled: bool,
    pub check_every_m: f64,
    pub search_radius_m: f64,
    pub min_travel_m: f64,
    pub search_half_width_m: f64,
    pub search_half_angle_rad: f64,
    pub min_score: f64,
    pub max_ambiguity: f64,
}

impl Default for LoopClosureConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            check_every_m: LOOP_CHECK_EVERY_DEFAULT_M,
            search_radius_m: LOOP_SEARCH_RADIUS_DEFAULT_M,
            min_travel_m: LOOP_MIN_TRAVEL_DEFAULT_M,
            search_half_width_m: LOOP_SEARCH_HALF_WIDTH_DEFAULT_M,
            search_half_angle_rad: LOOP_SEARCH_HALF_ANGLE_DEFAULT_DEG.to_radians(),
            min_score: LOOP_MIN_SCORE_DEFAULT,
            max_ambiguity: LOOP_MAX_AMBIGUITY_DEFAULT,
        }
    }
}

/// What the back end counted.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopClosureStats {
    pub keyframes: u64,
    /// Candidates verified.
    pub proposed: u64,
    /// Closures kept by the optimisation (or consistent with the estimate already).
    pub accepted: u64,
    /// Accepted closures that agreed with the current estimate, added without an optimisation.
    #[serde(default)]
    pub consistent: u64,
    pub rejected_low_score: u64,
    pub rejected_ambiguous: u64,
    pub rejected_registration: u64,
    /// Closures that passed verification but that the robust kernel switched off.
    pub rejected_by_kernel: u64,
    pub optimizations: u64,
    /// Insertions moved to corrected poses, over all rebases.
    pub rebased_insertions: u64,
    /// Wall time of each optimisation (a reporting figure only).
    pub optimization_time_ms: super::DurationSummary,
}

struct Keyframe {
    pose_in_map: Pose2,
    /// The scan, shared with the map's insertion history: its points are derived again when
    /// needed (at closures and rebuilds), rather than kept (16 bytes a point, 11 MB over the
    /// 4,600 keyframes of a trial on `ipa_office_g`).
    scan: Arc<Scan>,
    travelled_m: f64,
}

impl Keyframe {
    /// The scan's points in the robot frame, as the front end derived them.
    fn points_in_robot(&self) -> Vec<WorldPoint> {
        ScanPoints::from_scan(&self.scan).points_in_robot
    }
}

/// An insertion the front end made: its tick, its keyframe and its pose relative to it.
struct Insertion {
    tick: Tick,
    keyframe: usize,
    pose_in_keyframe: Pose2,
    /// The pose the replicas hold for it.
    sensor_pose_in_map: Pose2,
}

/// Poses corrected by an optimisation.
pub struct Correction {
    /// Insertions moved, in ascending tick order, with their new poses.
    pub moved: Vec<(Tick, Pose2)>,
    /// The corrected pose of the latest insertion (the robot's current estimate).
    pub current_pose_in_map: Pose2,
}

/// Keyframes, the pose graph and the insertions attached to them.
pub struct BackEnd {
    config: LoopClosureConfig,
    correlative: CorrelativeConfig,
    slam: SlamConfig,
    keyframes: Vec<Keyframe>,
    graph: PoseGraph,
    insertions: Vec<Insertion>,
    travelled_m: f64,
    last_pose: Option<Pose2>,
    next_check_m: f64,
    stats: LoopClosureStats,
    optimization_ms: Vec<f64>,
}

impl BackEnd {
    pub fn new(config: LoopClosureConfig, slam: SlamConfig) -> Self {
        Self {
            config,
            correlative: CorrelativeConfig::default(),
            slam,
            keyframes: Vec::new(),
            graph: PoseGraph::new(),
            insertions: Vec::new(),
            travelled_m: 0.0,
            last_pose: None,
            next_check_m: config.min_travel_m,
            stats: LoopClosureStats::default(),
            optimization_ms: Vec::new(),
        }
    }

    pub fn stats(&self) -> LoopClosureStats {
        LoopClosureStats {
            keyframes: self.keyframes.len() as u64,
            optimization_time_ms: super::DurationSummary::of(&self.optimization_ms),
            ..self.stats.clone()
        }
    }

    /// Every insertion's tick and current (corrected) pose, in tick order.
    pub fn trajectory(&self) -> Vec<(Tick, Pose2)> {
        self.insertions.iter().map(|i| (i.tick, i.sensor_pose_in_map)).collect()
    }

    /// The keyframes' scans at their current poses, in order: what the point cloud is rebuilt
    /// from after a correction.
    pub fn keyframe_scans(&self) -> impl Iterator<Item = (Pose2, Vec<WorldPoint>)> + '_ {
        self.keyframes.iter().map(|k| (k.pose_in_map, k.points_in_robot()))
    }

    /// Records the insertion of `scan` at `pose_in_map` at `tick`; may add a keyframe, look for
    /// a loop closure and optimise. Returns the correction when poses moved.
    pub fn on_insertion(&mut self, tick: Tick, pose_in_map: Pose2, scan: &Arc<Scan>) -> Option<Correction> {
        if let Some(last) = self.last_pose {
            self.travelled_m += last.position().distance_m(pose_in_map.position());
        }
        self.last_pose = Some(pose_in_map);
        let new_keyframe = match self.keyframes.last() {
            None => true,
            Some(k) => {
                k.pose_in_map.position().distance_m(pose_in_map.position()) >= KEYFRAME_DISTANCE_M
                    || normalize_angle_rad(k.pose_in_map.theta_rad - pose_in_map.theta_rad).abs()
                        >= KEYFRAME_ROTATION_DEG.to_radians()
            }
        };
        if new_keyframe {
            self.add_keyframe(pose_in_map, scan);
        }
        let keyframe = self.keyframes.len() - 1;
        let pose_in_keyframe = self.keyframes[keyframe].pose_in_map.between(pose_in_map);
        self.insertions.push(Insertion { tick, keyframe, pose_in_keyframe, sensor_pose_in_map: pose_in_map });
        if !(new_keyframe && self.config.enabled && self.travelled_m >= self.next_check_m) {
            return None;
        }
        self.next_check_m = self.travelled_m + self.config.check_every_m;
        let (candidate, measurement, information) = self.verified_closure(keyframe)?;
        self.close_loop(candidate, keyframe, measurement, information)
    }

    fn add_keyframe(&mut self, pose_in_map: Pose2, scan: &Arc<Scan>) {
        let index = self.graph.add_node(pose_in_map);
        if let Some(prev) = self.keyframes.last() {
            let measurement = prev.pose_in_map.between(pose_in_map);
            let d = measurement.x_m.hypot(measurement.y_m);
            let sigma_t = ODOMETRY_EDGE_SIGMA_BASE_M + ODOMETRY_EDGE_SIGMA_FRAC * d;
            let sigma_r = (ODOMETRY_EDGE_SIGMA_BASE_DEG + ODOMETRY_EDGE_SIGMA_DEG_PER_M * d).to_radians();
            let edge = PoseEdge {
                from: index - 1,
                to: index,
                measurement,
                information: information(sigma_t, sigma_r),
                kind: EdgeKind::Odometry,
            };
            // Consecutive nodes with a finite measurement and a diagonal information: valid.
            let _ = self.graph.add_edge(edge);
        }
        self.keyframes.push(Keyframe { pose_in_map, scan: Arc::clone(scan), travelled_m: self.travelled_m });
    }

    /// The nearest keyframe far enough behind, verified against keyframe `current`'s scan: the
    /// candidate and the measured pose of `current` relative to it.
    fn verified_closure(&mut self, current: usize) -> Option<(usize, Pose2, Matrix3<f64>)> {
        let now = &self.keyframes[current];
        let here = now.pose_in_map.position();
        let candidate = self.keyframes[..current]
            .iter()
            .enumerate()
            .filter(|(_, k)| now.travelled_m - k.travelled_m >= self.config.min_travel_m)
            .map(|(i, k)| (i, k.pose_in_map.position().distance_m(here)))
            .filter(|&(_, d)| d <= self.config.search_radius_m)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?
            .0;
        self.stats.proposed += 1;
        let lo = candidate.saturating_sub(SUBMAP_HALF_KEYFRAMES);
        let hi = (candidate + SUBMAP_HALF_KEYFRAMES).min(current - 1);
        let submap: Vec<(Pose2, Vec<WorldPoint>)> = self.keyframes[lo..=hi]
            .iter()
            .filter(|k| now.travelled_m - k.travelled_m >= self.config.min_travel_m)
            .map(|k| (k.pose_in_map, k.points_in_robot()))
            .collect();
        let reference: Vec<WorldPoint> = submap
            .iter()
            .flat_map(|(pose, points)| points.iter().map(|p| pose.transform_point(*p)))
            .collect();
        let now_points = now.points_in_robot();
        let grid = CorrelativeGrid::new(&reference, &self.correlative).ok()?;
        let window = SearchWindow {
            half_x_m: self.config.search_half_width_m,
            half_y_m: self.config.search_half_width_m,
            half_theta_rad: self.config.search_half_angle_rad,
        };
        let Some(found) = match_scan(&now_points, &grid, now.pose_in_map, window, &self.correlative) else {
            self.stats.rejected_low_score += 1;
            return None;
        };
        if found.score < self.config.min_score {
            self.stats.rejected_low_score += 1;
            return None;
        }
        if found.second_best_score > self.config.max_ambiguity * found.score {
            self.stats.rejected_ambiguous += 1;
            return None;
        }
        // Refine by ICP against the submap's points, with the strict quality test.
        let Some((refined, scan_information)) = self.refine(&submap, &now_points, found.pose_in_map) else {
            self.stats.rejected_registration += 1;
            return None;
        };
        let from = self.keyframes[candidate].pose_in_map;
        Some((candidate, from.between(refined), loop_information(&scan_information, from)))
    }

    /// ICP of `scan` against the submap from `guess`: the pose and the scan's information at it
    /// (`Σ j jᵀ`, map frame), if it passes the strict quality test.
    fn refine(
        &self,
        submap: &[(Pose2, Vec<WorldPoint>)],
        scan: &[WorldPoint],
        guess: Pose2,
    ) -> Option<(Pose2, Matrix3<f64>)> {
        let (mut lo, mut hi) = (guess.position(), guess.position());
        for (pose, points) in submap {
            for p in points {
                let q = pose.transform_point(*p);
                lo = WorldPoint::new(lo.x_m.min(q.x_m), lo.y_m.min(q.y_m));
                hi = WorldPoint::new(hi.x_m.max(q.x_m), hi.y_m.max(q.y_m));
            }
        }
        let margin = self.slam.correspondence_start_m + 0.5;
        let geometry = GridGeometry::covering(
            WorldPoint::new(lo.x_m - margin, lo.y_m - margin),
            WorldPoint::new(hi.x_m + margin, hi.y_m + margin),
            self.correlative.resolution_m,
        );
        let mut map =
            PointMap::new(geometry, self.slam.min_point_distance_m, self.slam.correspondence_start_m)
                .with_normal_radius(self.slam.normal_radius_m)
                .with_anchor_averaging(self.slam.anchor_averaging_gate_m);
        for (pose, points) in submap {
            for p in points {
                map.insert_seen_from(pose.transform_point(*p), pose.position());
            }
        }
        let points = ScanPoints { points_in_robot: scan.to_vec(), invalid_readings: 0 };
        let outcome = register(&points, &map, guess, &self.slam);
        let enough = f64::from(outcome.inliers) >= LOOP_MIN_INLIER_FRACTION * scan.len() as f64
            && outcome.inliers >= self.slam.min_correspondences;
        (outcome.converged && enough && outcome.rmse_m <= LOOP_MAX_RMSE_M)
            .then_some((outcome.pose_in_map, outcome.scan_information))
    }

    /// Adds the loop edge, optimises, and returns the correction if the closure was kept.
    fn close_loop(
        &mut self,
        from: usize,
        to: usize,
        measurement: Pose2,
        information: Matrix3<f64>,
    ) -> Option<Correction> {
        let edge = PoseEdge { from, to, measurement, information, kind: EdgeKind::LoopClosure };
        self.graph.add_edge(edge).ok()?;
        let edge_index = self.graph.edges().len() - 1;
        let predicted = self.keyframes[from].pose_in_map.compose(measurement);
        let current = self.keyframes[to].pose_in_map;
        if predicted.position().distance_m(current.position()) < LOOP_CONSISTENT_SHIFT_M
            && normalize_angle_rad(predicted.theta_rad - current.theta_rad).abs()
                < LOOP_CONSISTENT_TURN_DEG.to_radians()
        {
            self.stats.accepted += 1;
            self.stats.consistent += 1;
            return None;
        }
        let t0 = Instant::now();
        let report = self.graph.optimize(&PoseGraphConfig::default());
        self.optimization_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        self.stats.optimizations += 1;
        let weight = report.loop_edge_weights.iter().find(|(e, _)| *e == edge_index).map_or(0.0, |w| w.1);
        if weight < LOOP_MIN_WEIGHT {
            self.stats.rejected_by_kernel += 1;
        } else {
            self.stats.accepted += 1;
        }
        // Even a rejected closure's optimisation may have moved nodes (earlier closures now
        // weigh differently): follow the graph either way.
        for (k, node) in self.keyframes.iter_mut().zip(self.graph.nodes()) {
            k.pose_in_map = *node;
        }
        let min_turn = REBASE_MIN_TURN_DEG.to_radians();
        let mut moved = Vec::new();
        for ins in &mut self.insertions {
            let corrected = self.keyframes[ins.keyframe].pose_in_map.compose(ins.pose_in_keyframe);
            let shift = corrected.position().distance_m(ins.sensor_pose_in_map.position());
            let turn = normalize_angle_rad(corrected.theta_rad - ins.sensor_pose_in_map.theta_rad).abs();
            if shift >= REBASE_MIN_SHIFT_M || turn >= min_turn {
                ins.sensor_pose_in_map = corrected;
                moved.push((ins.tick, corrected));
            }
        }
        let last = self.insertions.last()?;
        self.last_pose = Some(last.sensor_pose_in_map);
        self.stats.rebased_insertions += moved.len() as u64;
        let current_pose_in_map = last.sensor_pose_in_map;
        (!moved.is_empty()).then_some(Correction { moved, current_pose_in_map })
    }
}

/// The information of a loop measurement `from⁻¹ ∘ X` (in `from`'s frame) given the scan's
/// information about `X` in the map frame, weighted and capped (see [`LOOP_EDGE_SCAN_SIGMA_M`]).
fn loop_information(scan_information_in_map: &Matrix3<f64>, from: Pose2) -> Matrix3<f64> {
    // X's translation is from's rotation applied to the measurement's: t = R z + t_from.
    let (s, c) = from.theta_rad.sin_cos();
    let a = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let w = 1.0 / (LOOP_EDGE_SCAN_SIGMA_M * LOOP_EDGE_SCAN_SIGMA_M);
    let mut info = a.transpose() * scan_information_in_map * a * w;
    info = (info + info.transpose()) * 0.5;
    let cap = 1.0 / (LOOP_EDGE_SIGMA_MIN_M * LOOP_EDGE_SIGMA_MIN_M);
    let t = nalgebra::Matrix2::new(info[(0, 0)], info[(0, 1)], info[(1, 0)], info[(1, 1)]);
    let largest = t.symmetric_eigenvalues().max();
    if largest > cap {
        info *= cap / largest;
    }
    info
}

fn information(sigma_t_m: f64, sigma_r_rad: f64) -> Matrix3<f64> {
    let t = 1.0 / (sigma_t_m * sigma_t_m);
    Matrix3::from_diagonal(&Vector3::new(t, t, 1.0 / (sigma_r_rad * sigma_r_rad)))
}
