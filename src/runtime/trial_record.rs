//! [`TrialRecord`]: a trial's runtime-independent bookkeeping (trajectory, goals, coverage curve, the status
//! of each tick) and its final [`TrialResult`]; [`termination_at`] is the one rule for when a trial ends
//! (no frontier left, Holz et al. 2010, sec. 3.1; stuck; the sim-time cap).

use super::in_process::TrialSetup;
use super::run_digest::RunDigest;
use super::trial_result::{CoverageSample, NodeTiming, TrajectoryError, TrialResult, TrialSummary};
use crate::config::TrialConfig;
use crate::evaluation::{
    MAP_CONSISTENCY_TOLERANCE_M, RPE_WINDOWS_M, TrajectoryRecorder, TrajectoryRow, align_trajectory,
    coverage_milestones, map_consistency, map_consistency_in, relative_pose_errors,
};
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::{
    ExplorerState, ExplorerStatus, Goal, PoseEstimate, Termination, Tick, TrialState, TrialStatus, TruePose,
};
use crate::nodes::LocalizationStats;
use std::collections::BTreeMap;

/// Sim-time period of the coverage curve's samples (and of the coverage in [`TrialStatus`]).
pub const COVERAGE_SAMPLE_PERIOD_S: f64 = 5.0;

/// The trial ends with tick `tick` when the explorer found no frontier left (the paper's
/// criterion), gave up as stuck, or the tick reached the sim-time cap. Every runtime, and the drive process of the
/// Zenoh deployment, applies this one rule.
pub fn termination_at(config: &TrialConfig, tick: Tick, explorer: &ExplorerStatus) -> Option<Termination> {
    if explorer.state == ExplorerState::NoFrontier {
        Some(Termination::NoFrontier)
    } else if explorer.state == ExplorerState::Stuck {
        Some(Termination::Stuck)
    } else if tick >= cap_ticks(config) {
        Some(Termination::TimeCap)
    } else {
        None
    }
}

/// The last tick a trial may run: `ceil(sim_time_cap_s / dt_s)`.
pub fn cap_ticks(config: &TrialConfig) -> Tick {
    (config.sim_time_cap_s / config.dt_s).ceil() as Tick
}

/// What the nodes counted, gathered by the runtime at the end of a trial.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeCounters {
    pub plans: u64,
    pub blocked_moves: u64,
    /// Explorer: times the robot got stuck on its path and the explorer planned around.
    pub stuck_events: u64,
    pub localization: LocalizationStats,
    pub timing_ms: BTreeMap<String, NodeTiming>,
}

/// The runtime-independent bookkeeping of a trial: every runtime (in-process, Zenoh processes)
/// feeds it each tick's messages in tick order and gets the same status, termination and summary.
pub struct TrialRecord<'a> {
    config: &'a TrialConfig,
    setup: &'a TrialSetup,
    recorder: TrajectoryRecorder,
    goals: Vec<Goal>,
    sample_every_ticks: u64,
    coverage_curve: Vec<CoverageSample>,
    last_tick: u64,
    last_pose_in_map: Pose2,
    last_frontier_cells: u32,
    digest: RunDigest,
}

impl<'a> TrialRecord<'a> {
    pub fn new(config: &'a TrialConfig, setup: &'a TrialSetup) -> Self {
        Self {
            config,
            setup,
            recorder: TrajectoryRecorder::default(),
            goals: Vec::new(),
            sample_every_ticks: ((COVERAGE_SAMPLE_PERIOD_S / config.dt_s).round() as u64).max(1),
            coverage_curve: Vec::new(),
            last_tick: 0,
            last_pose_in_map: Pose2::default(),
            last_frontier_cells: 0,
            digest: RunDigest::default(),
        }
    }

    /// The run digest the runtime feeds with each tick's messages and the drive's commands; it
    /// ends up as the summary's `run_digest`.
    pub fn digest(&mut self) -> &mut RunDigest {
        &mut self.digest
    }

    /// Records tick `truth.tick`: the true pose, the estimate, the goal published in this tick (if
    /// any), the explorer's status and the map after this tick's update. The returned status is
    /// `Finished` when the trial ends with this tick.
    pub fn record_tick(
        &mut self,
        truth: &TruePose,
        estimate: &PoseEstimate,
        goal: Option<&Goal>,
        explorer: &ExplorerStatus,
        map: &ReflectionGrid,
    ) -> TrialStatus {
        let tick = truth.tick;
        self.last_tick = tick;
        self.last_pose_in_map = estimate.pose_in_map;
        self.last_frontier_cells = explorer.frontier_cells;
        self.recorder.push(TrajectoryRow {
            tick,
            true_pose_in_world: truth.true_pose_in_world,
            pose_in_map: estimate.pose_in_map,
        });
        if let Some(goal) = goal {
            self.goals.push(*goal);
        }
        let finished = termination_at(self.config, tick, explorer);
        if tick.is_multiple_of(self.sample_every_ticks) || finished.is_some() {
            self.coverage_curve.push(CoverageSample {
                sim_time_s: tick as f64 * self.config.dt_s,
                path_length_m: self.recorder.path_length_m(),
                coverage: self.setup.coverage_reference.coverage(map),
            });
        }
        TrialStatus {
            tick,
            sim_time_s: tick as f64 * self.config.dt_s,
            path_length_m: self.recorder.path_length_m(),
            goals: self.goals.len() as u32,
            coverage: self.coverage_curve.last().map_or(0.0, |s| s.coverage),
            registration_failures: estimate.registration_failures,
            state: finished.map_or(TrialState::Running, TrialState::Finished),
        }
    }

    /// Why the trial ended, in words, with the figures that say so.
    fn termination_detail(&self, termination: Termination, counters: &NodeCounters) -> String {
        let p = self.last_pose_in_map;
        match termination {
            Termination::NoFrontier => "no reachable frontier left".to_string(),
            Termination::TimeCap => format!(
                "sim-time cap of {} s reached with {} frontier cells left",
                self.config.sim_time_cap_s, self.last_frontier_cells
            ),
            Termination::Stuck => format!(
                "no progress through {} consecutive recovery attempts (stuck events: {} in all, \
                 blocked moves: {}) near ({:.2}, {:.2}) m in the map frame",
                self.config.explorer.max_stuck_attempts,
                counters.stuck_events,
                counters.blocked_moves,
                p.x_m,
                p.y_m
            ),
            Termination::Error => "the trial failed".to_string(),
        }
    }

    /// Whether a tick was recorded at all.
    pub fn has_ticks(&self) -> bool {
        !self.recorder.rows().is_empty()
    }

    /// The result of a trial that could not run to its end: the ticks recorded so far, the
    /// termination `error` and `detail` (what failed) as its detail.
    pub fn finish_failed(
        self,
        final_map: ReflectionGrid,
        counters: NodeCounters,
        wall_time_s: f64,
        detail: String,
    ) -> TrialResult {
        let mut result = self.finish(Termination::Error, final_map, counters, wall_time_s);
        result.summary.termination_detail = detail;
        result
    }

    /// The trial's result, once [`Self::record_tick`] returned a finished status.
    pub fn finish(
        self,
        termination: Termination,
        final_map: ReflectionGrid,
        counters: NodeCounters,
        wall_time_s: f64,
    ) -> TrialResult {
        let config = self.config;
        let ate = TrajectoryError::of(self.recorder.rows());
        let alignment = align_trajectory(self.recorder.rows()).unwrap_or_default();
        let slam = counters.localization.slam.clone().unwrap_or_default();
        let rpe = relative_pose_errors(self.recorder.rows(), &RPE_WINDOWS_M);
        let p_free = config.explorer.traversability.p_free;
        let consistency = map_consistency(&final_map, &self.setup.world, p_free, MAP_CONSISTENCY_TOLERANCE_M);
        let consistency_aligned =
            map_consistency_in(&final_map, &self.setup.world, p_free, MAP_CONSISTENCY_TOLERANCE_M, |p| {
                alignment.map_to_world(p)
            });
        let final_coverage = self.setup.coverage_reference.coverage(&final_map);
        let rows = self.recorder.rows();
        let optimized_rows: Vec<TrajectoryRow> = slam
            .optimized_trajectory
            .iter()
            .filter_map(|&(tick, pose)| {
                let r = rows.get(usize::try_from(tick).ok()?).filter(|r| r.tick == tick)?;
                Some(TrajectoryRow { pose_in_map: pose, ..*r })
            })
            .collect();
        let optimized = (!optimized_rows.is_empty()).then(|| TrajectoryError::of(&optimized_rows));
        let summary = TrialSummary {
            world: config.world.clone(),
            strategy: config.strategy.to_string(),
            localization: config.localization.mode,
            seed: config.seed,
            start: self.setup.start,
            path_length_m: self.recorder.path_length_m(),
            coverage: final_coverage,
            coverage_aligned: self
                .setup
                .coverage_reference
                .coverage_in(&final_map, |p| alignment.world_to_map(p)),
            sim_time_s: self.last_tick as f64 * config.dt_s,
            wall_time_s,
            ticks: self.last_tick + 1,
            goals: self.goals.len() as u32,
            plans: counters.plans,
            termination,
            termination_detail: self.termination_detail(termination, &counters),
            trajectory_sha256: self.recorder.sha256_hex(),
            run_digest: self.digest.hex(),
            blocked_moves: counters.blocked_moves,
            stuck_events: counters.stuck_events,
            ate_rmse_m: ate.rmse_m,
            ate_max_m: ate.max_m,
            ate_rmse_deg: ate.rmse_deg,
            ate_aligned_rmse_m: alignment.aligned_rmse_m,
            ate_alignment_deg: alignment.rotation_rad.to_degrees(),
            rpe,
            map_occupied_cells: consistency.occupied_cells,
            map_inconsistent_fraction: consistency.inconsistent_fraction,
            map_inconsistent_fraction_aligned: consistency_aligned.inconsistent_fraction,
            registration_failures: slam.registration_failures,
            registration_failure_reasons: slam.failures,
            registrations: slam.registrations,
            icp_iterations_mean: slam.icp_iterations as f64 / slam.registrations.max(1) as f64,
            skipped_scans: slam.skipped_scans,
            invalid_readings: counters.localization.invalid_readings + slam.invalid_readings,
            map_points: slam.map_points,
            degenerate_registrations: slam.degenerate_registrations,
            relocalizations: slam.relocalizations,
            longest_dead_reckoning_m: slam.longest_dead_reckoning_m,
            first_registration: slam.first_registration,
            odometry_correction: slam.odometry_correction,
            heading_reference: slam.heading_reference,
            loop_closure: slam.loop_closure.clone(),
            optimized_ate_rmse_m: optimized.map(|e| e.rmse_m),
            optimized_ate_max_m: optimized.map(|e| e.max_m),
            registration_time_ms: slam.registration_time_ms,
            coverage_milestones: coverage_milestones(
                &self
                    .coverage_curve
                    .iter()
                    .map(|c| (c.sim_time_s, c.path_length_m, c.coverage))
                    .collect::<Vec<_>>(),
                final_coverage,
            ),
            coverage_curve: self.coverage_curve,
            timing_ms: counters.timing_ms,
            config: config.clone(),
        };
        TrialResult {
            summary,
            trajectory: self.recorder.rows().to_vec(),
            optimized_trajectory: slam.optimized_trajectory,
            goals: self.goals,
            final_map,
        }
    }
}
