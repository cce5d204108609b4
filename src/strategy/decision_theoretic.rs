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
//! * **Skipping hopeless candidates.** Candidates are scored in decreasing order of an upper bound
//!   on their utility (the gain bound of [`super::ScanSimulator::gain_upper_bound`]); once the
//!   bound of the next is below the best utility found, no later one can win or tie, and a scan
//!   is abandoned half-way when its bound drops below the best. The choice is exactly that of
//!   scoring every candidate ([`DecisionTheoretic::with_pruning`] turns this off to check), at
//!   a fraction of the cost: on the hospital, about 190 of the 500 scans are simulated.

use super::information_gain::{GainScratch, ScanSimulator};
use super::{
    ExplorationView, GoalChoice, Strategy, StrategyKind, closest_candidates, closest_of, decision_candidate,
};
use crate::geometry::{LaserConfig, Pose2, WorldPoint};
use crate::grid::{GridGeometry, NEIGHBOURS_8, ReflectionGrid};
use crate::message::{DECISION_CANDIDATES_MAX, Decision, DecisionCandidate, DtDecisionTerms, GoalReason};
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

/// One candidate pose: its cell (the pose is the cell's centre), its heading and the frontier
/// cell it was drawn around (and faces).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    flat: u32,
    heading_rad: f64,
    frontier: u32,
}

/// What the last decision saw (diagnostics and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DtDecision {
    /// Sampling attempts made.
    pub attempts: usize,
    /// Candidates drawn.
    pub candidates: usize,
    /// Candidates whose scan simulation was started (the others were out of the running by
    /// their bound; some of these were abandoned half-way).
    pub scored: usize,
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
    /// (optimistic log-utility, candidate index), the order candidates are scored in.
    order: Vec<(f64, u32)>,
    prune: bool,
    last: DtDecision,
    /// The last decision's fully simulated candidates.
    scores: Vec<DtCandidateScore>,
}

impl DecisionTheoretic {
    pub fn new(params: DecisionTheoreticParams) -> Self {
        Self {
            params,
            scratch: GainScratch::new(),
            candidates: Vec::new(),
            order: Vec::new(),
            prune: true,
            last: DtDecision::default(),
            scores: Vec::new(),
        }
    }

    /// With `false`, every candidate's scan is simulated, none skipped by its gain bound: the
    /// same choice, slower (for checking the pruning).
    pub fn with_pruning(mut self, prune: bool) -> Self {
        self.prune = prune;
        self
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
            self.candidates.push(Candidate { flat: flat as u32, heading_rad, frontier: frontier as u32 });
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

/// A candidate's pose (its cell's centre, its heading) and path length `L` in metres.
fn pose_and_length(view: &ExplorationView<'_>, candidate: Candidate) -> (Pose2, f64) {
    let geometry = view.grid.geometry();
    let flat = candidate.flat as usize;
    let centre = geometry.center_of(geometry.cell_at(flat));
    let path_length_m = f64::from(view.reachability.cost_cells(flat)) * geometry.resolution_m;
    (Pose2::new(centre.x_m, centre.y_m, candidate.heading_rad), path_length_m)
}

/// `ln I − λ · L`, −∞ for no gain.
fn log_utility(gain_nats: f64, lambda_per_m: f64, path_length_m: f64) -> f64 {
    if gain_nats > 0.0 { gain_nats.ln() - lambda_per_m * path_length_m } else { f64::NEG_INFINITY }
}

/// Evaluates `u(p) = I(p) · exp(−λ · L(p))` for one candidate; `None` if its scan proves it
/// cannot reach `to_beat` (a log-utility) half-way.
fn score(
    view: &ExplorationView<'_>,
    simulator: &mut ScanSimulator<'_>,
    sensor: &LaserConfig,
    lambda_per_m: f64,
    candidate: Candidate,
    to_beat: Option<f64>,
) -> Option<DtCandidateScore> {
    let (pose_in_map, path_length_m) = pose_and_length(view, candidate);
    let worth = |bound: f64| to_beat.is_none_or(|b| log_utility(bound, lambda_per_m, path_length_m) >= b);
    let gain_nats = simulator.scan_gain_if(pose_in_map, sensor, worth)?.gain_nats;
    let utility = gain_nats * (-lambda_per_m * path_length_m).exp();
    let log_utility = log_utility(gain_nats, lambda_per_m, path_length_m);
    Some(DtCandidateScore {
        flat: candidate.flat,
        pose_in_map,
        gain_nats,
        path_length_m,
        utility,
        log_utility,
    })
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
        self.scores.clear();
        if view.frontiers.is_empty() {
            self.last = DtDecision::default();
            return None;
        }
        let attempts = self.draw_candidates(view, rng);
        let Self { params, scratch, candidates, order, prune, scores, .. } = self;
        let (sensor, lambda) = (&params.sensor, params.lambda_per_m);
        let mut simulator = ScanSimulator::new(view.grid, scratch);
        // Optimistic log-utilities from the gain bound; candidates in decreasing order of them,
        // so that once the bound falls below the best utility found, no later candidate can
        // win (or tie): the choice is that of scoring every candidate.
        order.clear();
        order.extend(candidates.iter().enumerate().map(|(k, &c)| {
            let (pose, path_length_m) = pose_and_length(view, c);
            let bound = if *prune { simulator.gain_upper_bound(pose, sensor) } else { f64::INFINITY };
            (log_utility(bound, lambda, path_length_m), k as u32)
        }));
        if *prune {
            order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        }
        let mut best: Option<(DtCandidateScore, u32)> = None;
        let mut scored = 0;
        for &(optimistic, k) in order.iter() {
            if best.is_some_and(|(b, _)| optimistic < b.log_utility) {
                break;
            }
            scored += 1;
            let to_beat = if *prune { best.map(|(b, _)| b.log_utility) } else { None };
            let Some(s) = score(view, &mut simulator, sensor, lambda, candidates[k as usize], to_beat) else {
                continue;
            };
            scores.push(s);
            // Largest utility; ties to the lowest flat index, then to the first drawn.
            let better = best.is_none_or(|(b, bk)| {
                s.log_utility > b.log_utility
                    || (s.log_utility == b.log_utility && (s.flat, k) < (b.flat, bk))
            });
            if better {
                best = Some((s, k));
            }
        }
        let best = best.filter(|(b, _)| b.gain_nats > 0.0);
        self.last =
            DtDecision { attempts, candidates: self.candidates.len(), scored, best: best.map(|(b, _)| b) };
        match best {
            Some((b, k)) => {
                Some(GoalChoice { flat: b.flat, reason, observes: self.candidates[k as usize].frontier })
            }
            None => closest_of(view, view.frontiers.iter().copied())
                .map(|flat| GoalChoice::frontier(flat, reason)),
        }
    }

    /// The fully simulated candidates by utility (ties as the choice breaks them), or the
    /// closest frontier cells when the strategy fell back to the closest frontier.
    fn describe(&self, view: &ExplorationView<'_>, decision: &mut Decision) {
        let fell_back = self.last.best.is_none();
        decision.dt = Some(DtDecisionTerms {
            lambda_per_m: self.params.lambda_per_m,
            candidates: self.last.candidates as u32,
            attempts: self.last.attempts as u32,
            scored: self.last.scored as u32,
            fell_back_to_closest: fell_back,
        });
        if fell_back {
            decision.candidates =
                closest_candidates(view, view.frontiers.iter().copied(), DECISION_CANDIDATES_MAX);
            return;
        }
        let mut best: Vec<&DtCandidateScore> = self.scores.iter().collect();
        best.sort_by(|a, b| b.log_utility.total_cmp(&a.log_utility).then(a.flat.cmp(&b.flat)));
        decision.candidates = best
            .into_iter()
            .take(DECISION_CANDIDATES_MAX)
            .map(|s| DecisionCandidate {
                point_in_map: s.pose_in_map.position(),
                path_cost_m: s.path_length_m,
                gain_nats: Some(s.gain_nats),
                utility: Some(s.utility),
                ..decision_candidate(view, s.flat)
            })
            .collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::CellCounts;

    #[test]
    fn candidates_face_the_frontier_they_were_drawn_around() {
        let geometry = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 5, 5);
        let mut grid = ReflectionGrid::new(geometry);
        for flat in 0..25 {
            grid.set(flat, CellCounts { hits: 0, misses: 3 });
        }
        // Frontier (2, 2) with unknown neighbours (3, 2) and (3, 3).
        grid.set(2 * 5 + 3, CellCounts::default());
        grid.set(3 * 5 + 3, CellCounts::default());
        let (frontier, from) = (2 * 5 + 2, 5); // (2, 2) and (0, 1)
        let heading = heading_towards(&grid, &geometry, from, frontier);
        assert!((heading - 1.0f64.atan2(2.0)).abs() < 1e-12);
        // In the frontier cell itself: the mean direction of its unknown neighbours, 22.5°.
        let heading = heading_towards(&grid, &geometry, frontier, frontier);
        assert!((heading - std::f64::consts::FRAC_PI_8).abs() < 1e-12, "{heading}");
    }
}
