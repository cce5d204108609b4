//! The decision-theoretic reference strategy of González-Baños and Latombe (2002) as Holz et al.
//! (2010, sec. 3.2) apply it: draw `n` candidate poses from the free space in the vicinity of the
//! frontiers, score each by `u(p) = I(p) · exp(−λ · L(p))` — `I(p)` the expected information gain
//! of a scan simulated at `p` ([`super::expected_information_gain`]), `L(p)` the length of the
//! shortest path to `p` — and go to the best.
//!
//! # Choices the paper leaves open
//!
//! * **Sampling.** Each attempt picks a frontier cell uniformly, then a point uniformly in the disc
//!   of `sample_radius_m` around that cell's centre; the cell holding the point is a candidate if it
//!   is traversable and reachable (so the explorer can plan to it) and its centre is at least
//!   [`DT_MIN_CANDIDATE_DISTANCE_M`] from the robot. At most [`DT_ATTEMPTS_PER_SAMPLE`]` · n`
//!   attempts are made; all randomness comes from the trial's generator.
//! * **Heading.** The candidate pose is the centre of its cell, facing the frontier cell it was
//!   drawn around (the scanner's 180° field of view then covers that frontier). A candidate in the
//!   frontier cell itself faces the mean direction of the cell's unknown 8-neighbours.
//! * **Obstacles in simulated scans.** A beam stops at the first cell whose reflection probability
//!   in the current map is above 0.5 (see [`super::simulate_scan_gain`]); unknown space is assumed
//!   free and observed.
//! * **Choice.** The largest `u` wins; ties go to the lowest flat index, then to the first drawn.
//!   The goal is the candidate's cell. If no candidate could be drawn, or none has a positive
//!   gain, the strategy falls back to the closest frontier ([`closest_of`]).

use super::information_gain::{GainScratch, ScanSimulator};
use super::{ExplorationView, GoalChoice, Strategy, StrategyKind, closest_of};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{GridGeometry, NEIGHBOURS_8, ReflectionGrid};
use crate::message::GoalReason;
use crate::nodes::LaserConfig;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Candidate poses drawn per decision: n = 500 (Holz et al. 2010, sec. 3.3: "n > 500 samples did
/// not show considerable improvements").
pub const DT_SAMPLES_DEFAULT: usize = 500;
/// λ in u(p) = I(p)·exp(−λ·L(p)), per metre of path: 0.2 as suggested by González-Baños and
/// Latombe (2002) and used by Holz et al. (2010, sec. 3.2).
pub const DT_LAMBDA_DEFAULT: f64 = 0.2;
/// Candidates are drawn within this distance of a frontier cell ("in the vicinity of frontiers").
pub const DT_SAMPLE_RADIUS_DEFAULT_M: f64 = 1.0;
/// Sampling gives up after this many attempts per requested candidate.
pub const DT_ATTEMPTS_PER_SAMPLE: usize = 20;
/// Candidates whose centre lies closer than this to the robot are not drawn. The robot scans
/// continuously, so the place where it stands has just been scanned; and the explorer takes a
/// goal within its goal tolerance (0.15 m) as reached at once, while the robot cannot be told to
/// turn on the spot to a candidate's heading: a candidate under the robot would be chosen again and
/// again without the robot moving. 0.5 m is a few goal tolerances, half the sampling radius.
pub const DT_MIN_CANDIDATE_DISTANCE_M: f64 = 0.5;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecisionTheoreticParams {
    pub samples: usize,
    pub lambda_per_m: f64,
    pub sample_radius_m: f64,
    /// The laser the simulated scans use (the robot's own).
    pub sensor: LaserConfig,
}

impl Default for DecisionTheoreticParams {
    fn default() -> Self {
        Self {
            samples: DT_SAMPLES_DEFAULT,
            lambda_per_m: DT_LAMBDA_DEFAULT,
            sample_radius_m: DT_SAMPLE_RADIUS_DEFAULT_M,
            sensor: LaserConfig::default(),
        }
    }
}

/// One candidate pose: its cell (the pose is the cell's centre) and its heading.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    flat: u32,
    heading_rad: f64,
}

/// What the last decision saw (diagnostics and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DtDecision {
    /// Sampling attempts made.
    pub attempts: usize,
    /// Candidates drawn and scored.
    pub candidates: usize,
    /// The winning candidate's pose, gain `I` (nats), path length `L` (m) and utility `u`;
    /// `None` when the strategy fell back to the closest frontier.
    pub best: Option<DtCandidateScore>,
}

/// The score of one candidate pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DtCandidateScore {
    pub flat: u32,
    pub pose_in_map: Pose2,
    pub gain_nats: f64,
    pub path_length_m: f64,
    /// `I · exp(−λ · L)`.
    pub utility: f64,
    /// `ln I − λ · L` (−∞ for no gain): what candidates are compared by, so that a large `λ · L`
    /// does not underflow every utility to 0.
    pub log_utility: f64,
}

/// The decision-theoretic strategy, with its reusable buffers.
pub struct DecisionTheoretic {
    params: DecisionTheoreticParams,
    scratch: GainScratch,
    candidates: Vec<Candidate>,
    last: DtDecision,
}

impl DecisionTheoretic {
    pub fn new(params: DecisionTheoreticParams) -> Self {
        Self { params, scratch: GainScratch::new(), candidates: Vec::new(), last: DtDecision::default() }
    }

    pub fn params(&self) -> &DecisionTheoreticParams {
        &self.params
    }

    /// What the last [`Strategy::select_goal`] call saw and chose.
    pub fn last_decision(&self) -> DtDecision {
        self.last
    }

    /// Draws up to `params.samples` candidates into `self.candidates`; returns the attempts made.
    fn draw_candidates(&mut self, view: &ExplorationView<'_>, rng: &mut ChaCha8Rng) -> usize {
        self.candidates.clear();
        let geometry = *view.grid.geometry();
        let robot = view.pose_in_map.position();
        let n = self.params.samples;
        let radius_m = self.params.sample_radius_m;
        let max_attempts = n.saturating_mul(DT_ATTEMPTS_PER_SAMPLE);
        let mut attempts = 0;
        while self.candidates.len() < n && attempts < max_attempts {
            attempts += 1;
            let frontier = view.frontiers[rng.random_range(0..view.frontiers.len())] as usize;
            let rho_m = radius_m * rng.random::<f64>().sqrt();
            let phi_rad = TAU * rng.random::<f64>();
            let around = geometry.center_of(geometry.cell_at(frontier));
            let point =
                WorldPoint::new(around.x_m + rho_m * phi_rad.cos(), around.y_m + rho_m * phi_rad.sin());
            let Some(flat) = geometry.flat_index(geometry.cell_of(point)) else { continue };
            if !view.traversability.is_traversable(flat) || !view.reachability.is_reachable(flat) {
                continue;
            }
            let centre = geometry.center_of(geometry.cell_at(flat));
            if centre.distance_m(robot) < DT_MIN_CANDIDATE_DISTANCE_M {
                continue;
            }
            let heading_rad = heading_towards(view.grid, &geometry, flat, frontier);
            self.candidates.push(Candidate { flat: flat as u32, heading_rad });
        }
        attempts
    }
}

/// The heading from the centre of cell `from` to the centre of frontier cell `frontier`; if they
/// are the same cell, the mean direction of its unknown 8-neighbours (0 if they cancel out).
fn heading_towards(grid: &ReflectionGrid, geometry: &GridGeometry, from: usize, frontier: usize) -> f64 {
    let (a, b) = (geometry.cell_at(from), geometry.cell_at(frontier));
    let (mut dx, mut dy) = (f64::from(b.x - a.x), f64::from(b.y - a.y));
    if from == frontier {
        for (ox, oy) in NEIGHBOURS_8 {
            if geometry.flat_index(a.offset(ox, oy)).is_some_and(|n| grid.is_unknown(n)) {
                let len = f64::from(ox * ox + oy * oy).sqrt();
                dx += f64::from(ox) / len;
                dy += f64::from(oy) / len;
            }
        }
    }
    if dx == 0.0 && dy == 0.0 { 0.0 } else { dy.atan2(dx) }
}

/// Evaluates `u(p) = I(p) · exp(−λ · L(p))` for one candidate.
fn score(
    view: &ExplorationView<'_>,
    simulator: &mut ScanSimulator<'_>,
    sensor: &LaserConfig,
    lambda_per_m: f64,
    candidate: Candidate,
) -> DtCandidateScore {
    let geometry = view.grid.geometry();
    let flat = candidate.flat as usize;
    let centre = geometry.center_of(geometry.cell_at(flat));
    let pose_in_map = Pose2::new(centre.x_m, centre.y_m, candidate.heading_rad);
    let gain_nats = simulator.expected_information_gain(pose_in_map, sensor);
    let path_length_m = f64::from(view.reachability.cost_cells(flat)) * geometry.resolution_m;
    let utility = gain_nats * (-lambda_per_m * path_length_m).exp();
    let log_utility =
        if gain_nats > 0.0 { gain_nats.ln() - lambda_per_m * path_length_m } else { f64::NEG_INFINITY };
    DtCandidateScore { flat: candidate.flat, pose_in_map, gain_nats, path_length_m, utility, log_utility }
}

impl Strategy for DecisionTheoretic {
    fn kind(&self) -> StrategyKind {
        StrategyKind::DecisionTheoretic
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        if view.frontiers.is_empty() {
            self.last = DtDecision::default();
            return None;
        }
        let attempts = self.draw_candidates(view, rng);
        let mut best: Option<DtCandidateScore> = None;
        let Self { params, scratch, candidates, .. } = self;
        let mut simulator = ScanSimulator::new(view.grid, scratch);
        for &candidate in candidates.iter() {
            let s = score(view, &mut simulator, &params.sensor, params.lambda_per_m, candidate);
            let better = match best {
                None => true,
                Some(b) => {
                    s.log_utility > b.log_utility || (s.log_utility == b.log_utility && s.flat < b.flat)
                }
            };
            if better {
                best = Some(s);
            }
        }
        let best = best.filter(|b| b.gain_nats > 0.0);
        self.last = DtDecision { attempts, candidates: self.candidates.len(), best };
        match best {
            Some(b) => Some(GoalChoice { flat: b.flat, reason }),
            None => closest_of(view, view.frontiers.iter().copied()).map(|flat| GoalChoice { flat, reason }),
        }
    }
}
