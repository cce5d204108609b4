//! SE(2) pose-graph optimisation: the back end that turns odometry and loop-closure constraints
//! into a globally consistent trajectory.
//!
//! The error of an edge `i -> j` with measurement `Z` is `e = t2v(Z⁻¹ (Xᵢ⁻¹ Xⱼ))`, the angle
//! normalised, with the analytic Jacobians of Grisetti, Kümmerle, Stachniss and Burgard, "A
//! tutorial on graph-based SLAM" (IEEE ITS Magazine 2010, sec. IV-A); the first node is held
//! fixed (the gauge). Each iteration solves the sparse normal equations with a Cholesky
//! factorisation (`nalgebra-sparse`'s algorithm by 3 × 3 blocks, see [`super::block_cholesky`]),
//! its symbolic part computed once per call under a minimum-degree ordering of the poses
//! ([`super::elimination_order`]), and Levenberg-Marquardt damping guards the step.
//!
//! Robust kernel: **Dynamic Covariance Scaling** (Agarwal, Tipaldi, Spinello, Stachniss and
//! Burgard, "Robust map optimization using dynamic covariance scaling", ICRA 2013) on loop-closure
//! edges only: the error of a loop edge is scaled by `s = min(1, 2Φ / (Φ + χ²))`, i.e. its
//! information by `s²`. DCS was chosen over Cauchy/Huber because its scale is a closed form of
//! the edge's own χ², it has one parameter with a published, dataset-independent default, and
//! its scale is directly the "weight" a caller can threshold. A plain DCS from a drifted
//! odometry initialisation also scales down a *correct* closure whose χ² is still large; `Φ` is
//! therefore annealed from the largest initial loop χ² down to its final value, the graduated
//! non-convexity of Yang, Antonante, Tzoumas and Carlone, "Graduated non-convexity for robust
//! spatial perception" (RA-L 2020), applied to DCS's parameter. Odometry edges are never scaled.
//!
//! Everything runs single-threaded in a fixed order (edges in insertion order, block rows sorted,
//! the ordering's ties broken by the lowest pose): two runs on the same input give bit-identical
//! poses.

use super::block_cholesky::{Block, BlockCholesky};
use super::elimination_order::minimum_degree_order;
use crate::geometry::{Pose2, normalize_angle_rad};
use nalgebra::{Matrix3, Vector3};

/// Iterations at most. Annealing `Φ` by [`POSE_GRAPH_DCS_ANNEAL_FACTOR_DEFAULT`] from a χ² of
/// 10⁶ takes 20 iterations; a handful more converge at the final `Φ`.
pub const POSE_GRAPH_MAX_ITERATIONS_DEFAULT: u32 = 60;
/// Converged when no pose component moves more than this in one iteration (metres or radians):
/// 10 µm / 10 µrad, three orders of magnitude below the laser's 1 cm noise.
pub const POSE_GRAPH_CONVERGENCE_STEP_DEFAULT: f64 = 1e-5;
/// DCS's `Φ`: Agarwal et al. 2013 (sec. V) found `Φ = 1` to work across all their datasets.
pub const POSE_GRAPH_DCS_PHI_DEFAULT: f64 = 1.0;
/// Per iteration, the annealed `Φ` is divided by this until it reaches its final value. Yang et
/// al. 2020 use 1.4 per outer iteration of a full solve; one Gauss-Newton step per stage of a
/// nearly quadratic problem tolerates 2 (checked by the unit tests with a wrong closure).
pub const POSE_GRAPH_DCS_ANNEAL_FACTOR_DEFAULT: f64 = 2.0;
/// Initial Levenberg-Marquardt damping, relative to the diagonal of the normal equations
/// (Marquardt's scaling). Madsen, Nielsen and Tingleff, "Methods for non-linear least squares
/// problems" (2004, sec. 3.2) recommend 10⁻⁶..10⁻³ when the initial guess is good; odometry is.
pub const POSE_GRAPH_LM_INITIAL_DAMPING_DEFAULT: f64 = 1e-4;

/// Damping beyond which a step is given up (the problem is not improving any further).
const MAX_DAMPING: f64 = 1e8;
/// Smallest damping kept after successful steps.
const MIN_DAMPING: f64 = 1e-9;
/// The damping added on a diagonal entry that is zero (a pose without any constraint).
const DAMPING_FLOOR: f64 = 1e-6;

/// What an edge says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeKind {
    Odometry,
    LoopClosure,
}

/// A relative-pose constraint between two nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEdge {
    pub from: usize,
    pub to: usize,
    /// The pose of `to` expressed in `from`'s frame, i.e. `from.between(to)`.
    pub measurement: Pose2,
    /// Information (inverse covariance) of the measurement's (x, y, theta) in `from`'s frame.
    pub information: Matrix3<f64>,
    pub kind: EdgeKind,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseGraphError {
    #[error("edge refers to node {index}, but the graph has {node_count} nodes")]
    UnknownNode { index: usize, node_count: usize },
    #[error("edge connects node {0} with itself")]
    SelfLoop(usize),
    #[error("edge measurement is not finite: {0:?}")]
    NonFiniteMeasurement(Pose2),
    #[error("edge information matrix is not finite")]
    NonFiniteInformation,
    #[error("edge information matrix is not symmetric")]
    AsymmetricInformation,
    #[error("edge information matrix is not positive semi-definite (smallest eigenvalue {0})")]
    IndefiniteInformation(f64),
}

/// Parameters of [`PoseGraph::optimize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseGraphConfig {
    pub max_iterations: u32,
    pub convergence_step: f64,
    pub dcs_phi: f64,
    pub dcs_anneal_factor: f64,
    pub lm_initial_damping: f64,
}

impl Default for PoseGraphConfig {
    fn default() -> Self {
        Self {
            max_iterations: POSE_GRAPH_MAX_ITERATIONS_DEFAULT,
            convergence_step: POSE_GRAPH_CONVERGENCE_STEP_DEFAULT,
            dcs_phi: POSE_GRAPH_DCS_PHI_DEFAULT,
            dcs_anneal_factor: POSE_GRAPH_DCS_ANNEAL_FACTOR_DEFAULT,
            lm_initial_damping: POSE_GRAPH_LM_INITIAL_DAMPING_DEFAULT,
        }
    }
}

/// What [`PoseGraph::optimize`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizationReport {
    /// Linear solves whose step was taken.
    pub iterations: u32,
    /// Robust cost before and after: the sum over odometry edges of χ² = eᵀΩe plus, over loop
    /// edges, DCS's cost at the final `Φ` (χ² up to `Φ`, then `3Φ − 4Φ²/(Φ + χ²)`).
    pub initial_chi2: f64,
    pub final_chi2: f64,
    /// Per loop-closure edge (index into [`PoseGraph::edges`]), its DCS scale `s` in `0..=1` at
    /// the final poses and `Φ`: a closure well below 1 (say 0.1) was rejected.
    pub loop_edge_weights: Vec<(usize, f64)>,
    /// The last step was below the convergence threshold at the final `Φ`.
    pub converged: bool,
}

/// Poses in the map frame and the constraints between them.
#[derive(Debug, Clone, Default)]
pub struct PoseGraph {
    nodes: Vec<Pose2>,
    edges: Vec<PoseEdge>,
    /// Per edge, the information of the error `e` (in the measurement's frame): `Mᵀ Ω M` with
    /// `M = diag(R(Z), 1)`, since `e`'s translation is the `from`-frame residual rotated by `Z⁻¹`.
    error_information: Vec<Matrix3<f64>>,
    /// Per edge, the sine and cosine of its measurement's angle (computed once, not per
    /// linearisation).
    measurement_sin_cos: Vec<(f64, f64)>,
}

/// DCS's scale of an error with `chi2` (Agarwal et al. 2013, eq. 11).
fn dcs_scale(phi: f64, chi2: f64) -> f64 {
    (2.0 * phi / (phi + chi2)).min(1.0)
}

/// The robust cost whose IRLS weight `ρ'(χ²)` is DCS's `s²` (continuous at `χ² = Φ`).
fn dcs_cost(phi: f64, chi2: f64) -> f64 {
    if chi2 <= phi { chi2 } else { 3.0 * phi - 4.0 * phi * phi / (phi + chi2) }
}

/// An edge's error and its Jacobians with respect to the poses of `from` (A) and `to` (B), for
/// the measurement `z` whose angle has sine and cosine `(sz, cz)`.
#[inline]
fn linearize(
    xi: Pose2,
    xj: Pose2,
    z: Pose2,
    (sz, cz): (f64, f64),
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (si, ci) = xi.theta_rad.sin_cos();
    let (dx, dy) = (xj.x_m - xi.x_m, xj.y_m - xi.y_m);
    // Rᵢᵀ (tⱼ − tᵢ) and its derivative with respect to θᵢ.
    let (lx, ly) = (ci * dx + si * dy, -si * dx + ci * dy);
    let (ldx, ldy) = (-si * dx + ci * dy, -ci * dx - si * dy);
    let (ex, ey) = (lx - z.x_m, ly - z.y_m);
    let e = Vector3::new(
        cz * ex + sz * ey,
        -sz * ex + cz * ey,
        normalize_angle_rad(xj.theta_rad - xi.theta_rad - z.theta_rad),
    );
    // Rzᵀ Rᵢᵀ: the rotation of the world-frame translation into the error's frame.
    let (c, s) = (cz * ci - sz * si, cz * si + sz * ci);
    let rot = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    let b = rot;
    let mut a = -rot;
    a[(0, 2)] = cz * ldx + sz * ldy;
    a[(1, 2)] = -sz * ldx + cz * ldy;
    (e, a, b)
}

/// An edge's error and Jacobians at some poses (see [`linearize`]) and its χ² = eᵀΩe.
#[derive(Debug, Clone, Copy)]
struct EdgeLinearization {
    e: Vector3<f64>,
    a: Matrix3<f64>,
    b: Matrix3<f64>,
    chi2: f64,
}

impl PoseGraph {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a node at `initial` (map frame) and returns its index.
    pub fn add_node(&mut self, initial: Pose2) -> usize {
        self.nodes.push(initial);
        self.nodes.len() - 1
    }

    /// Adds `edge` after checking its nodes, measurement and information matrix.
    pub fn add_edge(&mut self, edge: PoseEdge) -> Result<(), PoseGraphError> {
        let node_count = self.nodes.len();
        for index in [edge.from, edge.to] {
            if index >= node_count {
                return Err(PoseGraphError::UnknownNode { index, node_count });
            }
        }
        if edge.from == edge.to {
            return Err(PoseGraphError::SelfLoop(edge.from));
        }
        if !edge.measurement.is_finite() {
            return Err(PoseGraphError::NonFiniteMeasurement(edge.measurement));
        }
        let info = edge.information;
        if info.iter().any(|v| !v.is_finite()) {
            return Err(PoseGraphError::NonFiniteInformation);
        }
        let scale = info.abs().max().max(f64::MIN_POSITIVE);
        if (info - info.transpose()).abs().max() > 1e-9 * scale {
            return Err(PoseGraphError::AsymmetricInformation);
        }
        let symmetric = (info + info.transpose()) * 0.5;
        let smallest = symmetric.symmetric_eigenvalues().min();
        if smallest < -1e-9 * scale {
            return Err(PoseGraphError::IndefiniteInformation(smallest));
        }
        let (s, c) = edge.measurement.theta_rad.sin_cos();
        let m = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        self.error_information.push(m.transpose() * symmetric * m);
        self.measurement_sin_cos.push((s, c));
        self.edges.push(edge);
        Ok(())
    }

    pub fn nodes(&self) -> &[Pose2] {
        &self.nodes
    }

    pub fn edges(&self) -> &[PoseEdge] {
        &self.edges
    }

    /// Every edge's linearisation at `poses`, in edge order, into `out`.
    fn linearize_all(&self, poses: &[Pose2], out: &mut Vec<EdgeLinearization>) {
        out.clear();
        let edges = self.edges.iter().zip(&self.error_information).zip(&self.measurement_sin_cos);
        out.extend(edges.map(|((edge, info), &sin_cos)| {
            let (e, a, b) = linearize(poses[edge.from], poses[edge.to], edge.measurement, sin_cos);
            EdgeLinearization { e, a, b, chi2: e.dot(&(info * e)) }
        }));
    }

    /// The robust cost with DCS parameter `phi` (see [`OptimizationReport`]) of the poses that
    /// `linearization` was taken at.
    fn cost(&self, linearization: &[EdgeLinearization], phi: f64) -> f64 {
        self.edges
            .iter()
            .zip(linearization)
            .map(|(edge, l)| match edge.kind {
                EdgeKind::Odometry => l.chi2,
                EdgeKind::LoopClosure => dcs_cost(phi, l.chi2),
            })
            .sum()
    }

    /// Optimises all poses but the first (see the module documentation).
    pub fn optimize(&mut self, config: &PoseGraphConfig) -> OptimizationReport {
        let phi_final = if config.dcs_phi.is_finite() && config.dcs_phi > 0.0 {
            config.dcs_phi
        } else {
            POSE_GRAPH_DCS_PHI_DEFAULT
        };
        let anneal = if config.dcs_anneal_factor.is_finite() && config.dcs_anneal_factor > 1.0 {
            config.dcs_anneal_factor
        } else {
            f64::INFINITY
        };
        // The linearisation at `self.nodes`, and at the step's candidate poses: a candidate taken
        // becomes the nodes, and its linearisation the next iteration's system (each edge is
        // linearised once per pose set, not again for the cost, the system and the report).
        let mut current = Vec::with_capacity(self.edges.len());
        let mut next = Vec::with_capacity(self.edges.len());
        self.linearize_all(&self.nodes, &mut current);
        let initial_chi2 = self.cost(&current, phi_final);
        let mut report = OptimizationReport {
            iterations: 0,
            initial_chi2,
            final_chi2: initial_chi2,
            loop_edge_weights: Vec::new(),
            converged: false,
        };
        if self.nodes.len() < 2 || self.edges.is_empty() {
            report.converged = true;
            report.loop_edge_weights = self.loop_weights(&current, phi_final);
            return report;
        }
        let max_loop_chi2 = self
            .edges
            .iter()
            .zip(&current)
            .filter(|(edge, _)| edge.kind == EdgeKind::LoopClosure)
            .map(|(_, l)| l.chi2)
            .fold(0.0, f64::max);
        let mut phi = if max_loop_chi2.is_finite() { max_loop_chi2.max(phi_final) } else { phi_final };
        let (system, cholesky) = BlockSystem::new(self.nodes.len(), &self.edges);
        let mut solver = Solver::new(cholesky, self.edges.len());
        let mut damping = config.lm_initial_damping.max(MIN_DAMPING);
        let mut candidate = self.nodes.clone();
        for _ in 0..config.max_iterations {
            // `self.cost(&current, phi)`, summed as it sums.
            let cost_before = solver.assemble(self, &system, &current, phi);
            let mut accepted = None;
            while damping <= MAX_DAMPING {
                let Some(step) = solver.solve(damping) else {
                    damping *= 10.0;
                    continue;
                };
                let mut step_max = 0.0f64;
                for (node, pose) in self.nodes.iter().enumerate() {
                    candidate[node] = match system.position[node] {
                        None => *pose,
                        Some(p) => {
                            let d = &step[3 * p..3 * p + 3];
                            step_max = step_max.max(d[0].abs()).max(d[1].abs()).max(d[2].abs());
                            Pose2::new(
                                pose.x_m + d[0],
                                pose.y_m + d[1],
                                normalize_angle_rad(pose.theta_rad + d[2]),
                            )
                        }
                    };
                }
                self.linearize_all(&candidate, &mut next);
                let cost_after = self.cost(&next, phi);
                if cost_after <= cost_before || step_max < config.convergence_step {
                    accepted = Some(step_max);
                    break;
                }
                damping *= 10.0;
            }
            let Some(step_max) = accepted else { break };
            std::mem::swap(&mut self.nodes, &mut candidate);
            std::mem::swap(&mut current, &mut next);
            report.iterations += 1;
            damping = (damping * 0.1).max(MIN_DAMPING);
            if phi <= phi_final && step_max < config.convergence_step {
                report.converged = true;
                break;
            }
            phi = (phi / anneal).max(phi_final);
        }
        report.final_chi2 = self.cost(&current, phi_final);
        report.loop_edge_weights = self.loop_weights(&current, phi_final);
        report
    }

    /// Per loop edge, its DCS scale at the poses `linearization` was taken at.
    fn loop_weights(&self, linearization: &[EdgeLinearization], phi: f64) -> Vec<(usize, f64)> {
        self.edges
            .iter()
            .zip(linearization)
            .enumerate()
            .filter(|(_, (edge, _))| edge.kind == EdgeKind::LoopClosure)
            .map(|(index, (_, l))| (index, dcs_scale(phi, l.chi2)))
            .collect()
    }
}

/// The block structure of the normal equations: the free poses (all but node 0) in a
/// minimum-degree order, and per edge where its blocks go in the factorisation's lower blocks.
struct BlockSystem {
    /// Per node, its block column (`None` for the fixed first node).
    position: Vec<Option<usize>>,
    /// Per edge, the index (into the lower blocks, see [`BlockCholesky::lower_pattern`]) of its
    /// (from, from) block, its (to, to) block and its off-diagonal block below the diagonal;
    /// `usize::MAX` where a node is the fixed one.
    slots: Vec<[usize; 3]>,
}

impl BlockSystem {
    /// The system of `edges` over `node_count` nodes and the symbolic factorisation of its
    /// pattern.
    fn new(node_count: usize, edges: &[PoseEdge]) -> (Self, BlockCholesky) {
        // Free nodes are 1..node_count, numbered 0.. in the elimination order's graph.
        let free = node_count - 1;
        let free_edges = edges.iter().filter(|e| e.from > 0 && e.to > 0).map(|e| (e.from - 1, e.to - 1));
        let order = minimum_degree_order(free, free_edges);
        let mut position = vec![None; node_count];
        for (p, &v) in order.iter().enumerate() {
            position[v + 1] = Some(p);
        }
        // Per block column, the block rows below its diagonal.
        let mut columns = vec![Vec::new(); free];
        for e in edges {
            if let (Some(i), Some(j)) = (position[e.from], position[e.to]) {
                columns[i.min(j)].push(i.max(j) as u32);
            }
        }
        let cholesky = BlockCholesky::new(&columns);
        let first = |col: usize| cholesky.lower_offset(col);
        let below = |col: usize, row: usize| {
            let lane = cholesky.lower_pattern(col);
            first(col) + lane.partition_point(|&r| (r as usize) < row)
        };
        let slots = edges
            .iter()
            .map(|e| {
                let (i, j) = (position[e.from], position[e.to]);
                let diagonal = |p: Option<usize>| p.map_or(usize::MAX, first);
                let off = match (i, j) {
                    (Some(i), Some(j)) => below(i.min(j), i.max(j)),
                    _ => usize::MAX,
                };
                [diagonal(i), diagonal(j), off]
            })
            .collect();
        (Self { position, slots }, cholesky)
    }
}

/// Adds `m` to `block` (row-major).
#[inline]
fn add_block(block: &mut Block, m: &Matrix3<f64>) {
    for ri in 0..3 {
        for ci in 0..3 {
            block[3 * ri + ci] += m[(ri, ci)];
        }
    }
}

/// The numeric side: values, right-hand side and the factorisation, reused across iterations.
struct Solver {
    /// The normal equations' matrix: its blocks on and below the diagonal (the factorisation
    /// reads no other), in the factorisation's order.
    blocks: Vec<Block>,
    damped: Vec<Block>,
    /// Minus the gradient, per scalar column.
    rhs: Vec<f64>,
    solution: Vec<f64>,
    cholesky: BlockCholesky,
    /// Per edge, its robust cost at the last assembly (summed in edge order).
    costs: Vec<f64>,
}

impl Solver {
    /// The solver of a system whose pattern `cholesky` factorises, with `edges` edges.
    fn new(cholesky: BlockCholesky, edges: usize) -> Self {
        let n = 3 * cholesky.block_columns();
        let blocks = cholesky.lower_block_count();
        Self {
            blocks: vec![[0.0; 9]; blocks],
            damped: vec![[0.0; 9]; blocks],
            rhs: vec![0.0; n],
            solution: vec![0.0; n],
            cholesky,
            costs: Vec::with_capacity(edges),
        }
    }

    /// The normal equations at the poses `linearization` was taken at, loop edges scaled by DCS
    /// with `phi`. Returns the robust cost there, `graph.cost(linearization, phi)` bit for bit
    /// (the same terms and summation).
    fn assemble(
        &mut self,
        graph: &PoseGraph,
        system: &BlockSystem,
        linearization: &[EdgeLinearization],
        phi: f64,
    ) -> f64 {
        self.blocks.fill([0.0; 9]);
        self.rhs.fill(0.0);
        self.costs.clear();
        let edges = graph.edges.iter().zip(&graph.error_information).zip(linearization);
        for (((edge, info), l), slots) in edges.zip(&system.slots) {
            let (e, a, b, chi2) = (l.e, l.a, l.b, l.chi2);
            let info = match edge.kind {
                EdgeKind::Odometry => {
                    self.costs.push(chi2);
                    *info
                }
                EdgeKind::LoopClosure => {
                    self.costs.push(dcs_cost(phi, chi2));
                    let s = dcs_scale(phi, chi2);
                    info * (s * s)
                }
            };
            let (ia, ib) = (a.transpose() * info, b.transpose() * info);
            let (pi, pj) = (system.position[edge.from], system.position[edge.to]);
            if let Some(i) = pi {
                add_block(&mut self.blocks[slots[0]], &(ia * a));
                let g = ia * e;
                for k in 0..3 {
                    self.rhs[3 * i + k] -= g[k];
                }
            }
            if let Some(j) = pj {
                add_block(&mut self.blocks[slots[1]], &(ib * b));
                let g = ib * e;
                for k in 0..3 {
                    self.rhs[3 * j + k] -= g[k];
                }
            }
            // Of the two off-diagonal blocks, the one below the diagonal: (row j, column i) if
            // j comes later in the elimination order, else (row i, column j).
            match (pi, pj) {
                (Some(i), Some(j)) if j > i => add_block(&mut self.blocks[slots[2]], &(ib * a)),
                (Some(_), Some(_)) => add_block(&mut self.blocks[slots[2]], &(ia * b)),
                _ => {}
            }
        }
        self.costs.iter().copied().sum()
    }

    /// The step for damping `lambda` (Marquardt: `λ·diag(H)`), `None` if not positive definite.
    fn solve(&mut self, lambda: f64) -> Option<&[f64]> {
        self.damped.copy_from_slice(&self.blocks);
        for col in 0..self.cholesky.block_columns() {
            let at = self.cholesky.lower_offset(col);
            for d in [0, 4, 8] {
                self.damped[at][d] += lambda * self.blocks[at][d].max(DAMPING_FLOOR);
            }
        }
        if !self.cholesky.factor(&self.damped) {
            return None;
        }
        self.solution.copy_from_slice(&self.rhs);
        if !self.cholesky.solve_in_place(&mut self.solution) {
            return None;
        }
        let step = self.solution.as_slice();
        step.iter().all(|v| v.is_finite()).then_some(step)
    }
}
