use super::trial_result::{NodeTiming, TrialResult, TrialSummary};
use crate::config::TrialConfig;
use crate::evaluation::{CoverageReference, TrajectoryRecorder, TrajectoryRow};
use crate::geometry::Pose2;
use crate::message::{ExplorerState, Goal, Termination, TrialState, TrialStatus};
use crate::nodes::{DriveNode, ExplorerNode, LocalizationNode, SensorNode};
use crate::world::{FootprintCollider, World};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrialError {
    #[error("start pose ({x:.3}, {y:.3}) is outside the map")]
    StartOutsideMap { x: f64, y: f64 },
    #[error("start pose ({x:.3}, {y:.3}) puts the {radius:.2} m footprint inside an obstacle")]
    StartInObstacle { x: f64, y: f64, radius: f64 },
}

/// A world and start pose, checked, with what the trial derives from them once.
pub struct TrialSetup {
    pub world: Arc<World>,
    pub start: Pose2,
    pub coverage_reference: CoverageReference,
}

impl TrialSetup {
    pub fn new(world: Arc<World>, start: Pose2, config: &TrialConfig) -> Result<Self, TrialError> {
        let (x, y) = (start.x_m, start.y_m);
        let g = world.geometry();
        if !start.is_finite() || g.flat_index(g.cell_of(start.position())).is_none() {
            return Err(TrialError::StartOutsideMap { x, y });
        }
        let radius = config.drive.footprint_radius_m;
        if FootprintCollider::new(&world).footprint_collides(start.position(), radius) {
            return Err(TrialError::StartInObstacle { x, y, radius });
        }
        let coverage_reference = CoverageReference::new(&world, start.position(), radius);
        Ok(Self { world, start, coverage_reference })
    }
}

#[derive(Default)]
struct Stopwatch {
    total_s: f64,
    max_s: f64,
}

impl Stopwatch {
    fn time<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let t0 = Instant::now();
        let out = f();
        let dt = t0.elapsed().as_secs_f64();
        self.total_s += dt;
        self.max_s = self.max_s.max(dt);
        out
    }

    fn timing(&self, ticks: u64) -> NodeTiming {
        NodeTiming {
            total_ms: self.total_s * 1e3,
            mean_per_tick_ms: if ticks > 0 { self.total_s * 1e3 / ticks as f64 } else { 0.0 },
            max_ms: self.max_s * 1e3,
        }
    }
}

/// Runs one trial in this thread, node after node, tick after tick, without sleeping.
/// `on_status` sees the trial's status after every tick.
pub fn run_trial(
    config: &TrialConfig,
    setup: &TrialSetup,
    mut on_status: impl FnMut(&TrialStatus),
) -> TrialResult {
    let wall = Instant::now();
    let world = &setup.world;
    let g = world.geometry();
    let map_geometry = config.map.geometry_for(g.origin, g.max_corner());
    let seed = config.seed;
    let mut sensor = SensorNode::new(config.laser, world.clone(), seed);
    let mut drive = DriveNode::new(config.drive, config.dt_s, world, setup.start, seed);
    let mut localization = LocalizationNode::new(map_geometry);
    let mut explorer = ExplorerNode::new(config.explorer.clone(), config.dt_s, map_geometry, seed);

    let mut watches: [Stopwatch; 4] = Default::default();
    let mut recorder = TrajectoryRecorder::default();
    let mut goals: Vec<Goal> = Vec::new();
    let (mut true_pose, mut odometry) = drive.initial_outputs();
    let cap_ticks = (config.sim_time_cap_s / config.dt_s).ceil() as u64;
    let termination = loop {
        let tick = true_pose.tick;
        let scan = watches[0].time(|| sensor.step(&true_pose));
        let loc = watches[1].time(|| localization.step(&scan, &odometry, &true_pose));
        let out = watches[2].time(|| explorer.step(&loc.estimate, &loc.map_update));
        recorder.push(TrajectoryRow {
            tick,
            true_pose_in_world: true_pose.true_pose_in_world,
            pose_in_map: loc.estimate.pose_in_map,
        });
        if let Some(goal) = out.goal {
            goals.push(goal);
        }
        let finished = if out.status.state == ExplorerState::NoFrontier {
            Some(Termination::NoFrontier)
        } else if tick >= cap_ticks {
            Some(Termination::TimeCap)
        } else {
            None
        };
        on_status(&TrialStatus {
            tick,
            sim_time_s: tick as f64 * config.dt_s,
            path_length_m: recorder.path_length_m(),
            goals: goals.len() as u32,
            state: finished.map_or(TrialState::Running, TrialState::Finished),
        });
        if let Some(t) = finished {
            break t;
        }
        let moved = watches[3].time(|| drive.step(&loc.estimate, &out.status, out.path.as_ref()));
        true_pose = moved.true_pose;
        odometry = moved.odometry;
    };
    let ticks = true_pose.tick + 1;
    let final_map = localization.grid().clone();
    let coverage = setup.coverage_reference.coverage(&final_map);
    let timing_ms: BTreeMap<String, NodeTiming> = ["sensor", "localization", "explorer", "drive"]
        .iter()
        .zip(watches.iter())
        .map(|(name, w)| (name.to_string(), w.timing(ticks)))
        .collect();
    let summary = TrialSummary {
        world: config.world.clone(),
        strategy: config.strategy.to_string(),
        seed,
        start: setup.start,
        path_length_m: recorder.path_length_m(),
        coverage,
        sim_time_s: true_pose.tick as f64 * config.dt_s,
        wall_time_s: wall.elapsed().as_secs_f64(),
        ticks,
        goals: goals.len() as u32,
        plans: explorer.plans(),
        termination,
        trajectory_sha256: recorder.sha256_hex(),
        blocked_moves: drive.blocked_moves(),
        timing_ms,
        config: config.clone(),
    };
    TrialResult { summary, trajectory: recorder.rows().to_vec(), goals, final_map }
}
