//! The in-process runtime: [`run_trial`] runs a whole trial in one thread, node after node and tick after
//! tick, without sleeping; a [`TickObserver`] (several through [`ObserverFanOut`]) sees each tick's
//! [`TickMessages`].

use super::trial_record::{NodeCounters, TrialRecord};
use super::trial_result::{NodeTiming, TrialResult};
use crate::config::TrialConfig;
use crate::evaluation::CoverageReference;
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::{Odometry, Scan, TrialState, TrialStatus, TruePose, VelocityCommand};
use crate::nodes::{
    DriveNode, ExplorerNode, ExplorerOutput, LocalizationNode, LocalizationOutput, SensorNode,
};
use crate::slam::DurationSummary;
use crate::strategy::Strategy;
use crate::trial_keys::NodeId;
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
        coverage_reference.prepare_for(&config.map_geometry(&world));
        Ok(Self { world, start, coverage_reference })
    }
}

#[derive(Default)]
struct Stopwatch {
    total_s: f64,
    max_s: f64,
    /// The last step's duration.
    last_s: f64,
    /// The durations of the steps marked as plans, in ms (the explorer's).
    plans_ms: Vec<f64>,
}

impl Stopwatch {
    fn time<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let t0 = Instant::now();
        let out = f();
        let dt = t0.elapsed().as_secs_f64();
        self.total_s += dt;
        self.max_s = self.max_s.max(dt);
        self.last_s = dt;
        out
    }

    /// Counts the last step as a plan.
    fn last_was_plan(&mut self) {
        self.plans_ms.push(self.last_s * 1e3);
    }

    fn timing(&self, ticks: u64) -> NodeTiming {
        NodeTiming {
            total_ms: self.total_s * 1e3,
            mean_per_tick_ms: if ticks > 0 { self.total_s * 1e3 / ticks as f64 } else { 0.0 },
            max_ms: self.max_s * 1e3,
            plan_ms: (!self.plans_ms.is_empty()).then(|| DurationSummary::of(&self.plans_ms)),
        }
    }
}

/// One tick's messages as they flowed between the nodes, with the map they built: what an
/// observer of an in-process trial (a recorder, a monitor) sees.
pub struct TickMessages<'a> {
    pub true_pose: &'a TruePose,
    pub odometry: &'a Odometry,
    pub scan: &'a Scan,
    pub localization: &'a LocalizationOutput,
    pub explorer: &'a ExplorerOutput,
    /// The drive's command of this tick; none in the last tick, where the drive does not step.
    pub command: Option<&'a VelocityCommand>,
    pub status: &'a TrialStatus,
    /// The localization's reflection grid after this tick's update.
    pub grid: &'a ReflectionGrid,
}

/// Sees every tick of an in-process trial. It cannot change the trial: it gets shared
/// references, and an observer that fails (a full disk) keeps its error to itself.
pub trait TickObserver {
    fn on_tick(&mut self, tick: &TickMessages<'_>);
}

impl<F: FnMut(&TickMessages<'_>)> TickObserver for F {
    fn on_tick(&mut self, tick: &TickMessages<'_>) {
        self(tick)
    }
}

/// Several observers, each seeing every tick in the order given: a recording, a live view and a
/// pace at once.
pub struct ObserverFanOut<'a> {
    observers: Vec<&'a mut dyn TickObserver>,
}

impl<'a> ObserverFanOut<'a> {
    pub fn new(observers: impl IntoIterator<Item = &'a mut dyn TickObserver>) -> Self {
        Self { observers: observers.into_iter().collect() }
    }

    /// Adds an observer after those already there.
    pub fn push(&mut self, observer: &'a mut dyn TickObserver) {
        self.observers.push(observer);
    }
}

impl TickObserver for ObserverFanOut<'_> {
    fn on_tick(&mut self, tick: &TickMessages<'_>) {
        for observer in &mut self.observers {
            observer.on_tick(tick);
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
    run_trial_observed(config, setup, &mut |t: &TickMessages<'_>| on_status(t.status))
}

/// [`run_trial`] with an observer that sees each tick's messages.
pub fn run_trial_observed(
    config: &TrialConfig,
    setup: &TrialSetup,
    observer: &mut dyn TickObserver,
) -> TrialResult {
    let explorer = config.explorer_node(config.map_geometry(&setup.world));
    run_with_explorer(config, setup, explorer, observer)
}

/// [`run_trial_observed`] with a strategy of one's own in the explorer instead of the
/// configured one (which still names the trial in its summary): how a researcher tries a new
/// strategy on the paper's worlds (`examples/custom_strategy.rs`).
pub fn run_trial_with_strategy(
    config: &TrialConfig,
    setup: &TrialSetup,
    strategy: Box<dyn Strategy>,
    observer: &mut dyn TickObserver,
) -> TrialResult {
    let explorer = config.explorer_node(config.map_geometry(&setup.world)).with_strategy(strategy);
    run_with_explorer(config, setup, explorer, observer)
}

fn run_with_explorer(
    config: &TrialConfig,
    setup: &TrialSetup,
    mut explorer: ExplorerNode,
    observer: &mut dyn TickObserver,
) -> TrialResult {
    let wall = Instant::now();
    let world = &setup.world;
    let map_geometry = config.map_geometry(world);
    let seed = config.seed;
    let mut sensor = SensorNode::new(config.laser, world.clone(), seed);
    let mut drive = DriveNode::new(config.drive, config.dt_s, world, setup.start, seed);
    // The explorer's replica is the trial's map (see `LocalizationNode::without_grid`).
    let mut localization = LocalizationNode::without_grid(&config.localization, map_geometry);

    let (mut sensor_watch, mut slam_watch, mut explorer_watch, mut drive_watch) =
        (Stopwatch::default(), Stopwatch::default(), Stopwatch::default(), Stopwatch::default());
    let mut record = TrialRecord::new(config, setup);
    let (mut true_pose, mut odometry) = drive.initial_outputs();
    let termination = loop {
        let scan = sensor_watch.time(|| sensor.step(&true_pose));
        let loc = slam_watch.time(|| localization.step(&scan, &odometry, &true_pose));
        let out = explorer_watch.time(|| explorer.step(&loc.estimate, &loc.map_update));
        if out.decision.is_some() {
            explorer_watch.last_was_plan();
        }
        let status =
            record.record_tick(&true_pose, &loc.estimate, out.goal.as_ref(), &out.status, explorer.grid());
        record.digest().add_tick(
            &loc.estimate,
            &loc.map_update,
            &out.status,
            out.goal.as_ref(),
            out.path.as_ref(),
        );
        let moved = match status.state {
            TrialState::Finished(t) => Err(t),
            TrialState::Running => {
                Ok(drive_watch.time(|| drive.step(&loc.estimate, &out.status, out.path.as_ref())))
            }
        };
        observer.on_tick(&TickMessages {
            true_pose: &true_pose,
            odometry: &odometry,
            scan: &scan,
            localization: &loc,
            explorer: &out,
            command: moved.as_ref().ok().map(|m| &m.command),
            status: &status,
            grid: explorer.grid(),
        });
        match moved {
            Err(t) => break t,
            Ok(m) => {
                record.digest().add_command(&m.command);
                true_pose = m.true_pose;
                odometry = m.odometry;
            }
        }
    };
    let ticks = true_pose.tick + 1;
    let timing_ms: BTreeMap<String, NodeTiming> = [
        (NodeId::Sensor, sensor_watch),
        (NodeId::Slam, slam_watch),
        (NodeId::Explorer, explorer_watch),
        (NodeId::Drive, drive_watch),
    ]
    .iter()
    .map(|(node, w)| (node.timing_label().to_string(), w.timing(ticks)))
    .collect();
    let counters = NodeCounters {
        plans: explorer.plans(),
        blocked_moves: drive.blocked_moves(),
        stuck_events: explorer.stuck_events(),
        localization: localization.stats(),
        timing_ms,
    };
    // Moved, not copied, and the explorer's and localization's other state freed first: on a
    // 4.7-million-cell map the grid is about 10 MB, and the evaluation below needs only it.
    drop(localization);
    let final_map = explorer.into_grid();
    record.finish(termination, final_map, counters, wall.elapsed().as_secs_f64())
}
