//! The glue between a node's step function and the wire: which channels it reads, when a tick's
//! inputs are complete, and what it publishes. The step functions themselves are
//! [`crate::nodes`]'s, called exactly as [`crate::runtime::run_trial`] calls them.

use super::{Channel, NodeId, TransportError};
use crate::codec::{
    Authenticated, CodecError, ExplorerTick, MapSnapshot, NodeReport, TrialAuth, TrialKey, TrialSpec,
    WireMessage, decode_authenticated,
};
use crate::config::TrialConfig;
use crate::message::{MapUpdate, Odometry, PoseEstimate, Scan, Tick, TruePose};
use crate::nodes::{DriveNode, ExplorerNode, LocalizationNode, SensorNode};
use crate::runtime::termination_at;
use crate::world::{FreeRule, World, resolve_world};
use std::sync::Arc;

/// The chain inputs of one tick, as they arrive.
#[derive(Debug, Default)]
pub struct TickInputs {
    pub truth: Option<TruePose>,
    pub odometry: Option<Odometry>,
    pub scan: Option<Scan>,
    pub estimate: Option<PoseEstimate>,
    pub map_update: Option<MapUpdate>,
    pub explorer: Option<ExplorerTick>,
}

impl TickInputs {
    pub fn has(&self, channel: Channel) -> bool {
        match channel {
            Channel::Truth => self.truth.is_some(),
            Channel::Odometry => self.odometry.is_some(),
            Channel::Scan => self.scan.is_some(),
            Channel::Pose => self.estimate.is_some(),
            Channel::MapUpdate => self.map_update.is_some(),
            Channel::Explorer => self.explorer.is_some(),
            _ => true,
        }
    }

    /// Decodes the authenticated `payload` as `channel`'s message of run `run_id` and stores it
    /// in its slot. `Ok(false)`: the slot was already filled (a duplicate, left unchanged).
    pub fn fill(
        &mut self,
        channel: Channel,
        payload: &Authenticated<'_>,
        run_id: u64,
    ) -> Result<bool, CodecError> {
        fn put<M: WireMessage>(
            slot: &mut Option<M>,
            payload: &Authenticated<'_>,
            run_id: u64,
        ) -> Result<bool, CodecError> {
            let (_, m) = decode_authenticated::<M>(payload, Some(run_id))?;
            if slot.is_some() {
                return Ok(false);
            }
            *slot = Some(m);
            Ok(true)
        }
        match channel {
            Channel::Truth => put(&mut self.truth, payload, run_id),
            Channel::Odometry => put(&mut self.odometry, payload, run_id),
            Channel::Scan => put(&mut self.scan, payload, run_id),
            Channel::Pose => put(&mut self.estimate, payload, run_id),
            Channel::MapUpdate => put(&mut self.map_update, payload, run_id),
            Channel::Explorer => put(&mut self.explorer, payload, run_id),
            _ => Ok(false),
        }
    }
}

/// What one step publishes, in order, and whether it was the node's last.
#[derive(Debug, Default)]
pub struct StepOutputs {
    pub messages: Vec<(Channel, Vec<u8>)>,
    /// The trial ends with this tick: the node steps no more.
    pub last: bool,
}

impl StepOutputs {
    fn push<M: WireMessage>(&mut self, channel: Channel, m: &M, auth: &TrialAuth) -> Result<(), CodecError> {
        self.messages.push((channel, auth.encode(m)?));
        Ok(())
    }
}

/// A node as the node loop drives it.
pub trait ChainNode {
    /// The name in its keys and liveliness token.
    const NODE: NodeId;
    /// The channels whose tick-`k` messages make up tick `k`'s inputs.
    const INPUTS: &'static [Channel];
    /// The channels it publishes.
    const OUTPUTS: &'static [Channel];
    /// Whether it publishes tick 0 on the launcher's start signal (the drive).
    const STARTS_CHAIN: bool = false;
    /// Flow control: step tick `k` only once the launcher recorded tick `k - window` (from its
    /// `status`), so no queue between the nodes and the launcher grows without bound. Only the
    /// drive, which starts every tick, needs it.
    const FLOW_WINDOW: Option<u64> = None;

    /// The run and key it seals its payloads with and checks its inputs against.
    fn auth(&self) -> &TrialAuth;
    /// Outputs published on the start signal.
    fn start(&mut self) -> Result<StepOutputs, CodecError> {
        Ok(StepOutputs::default())
    }
    /// Acts on a complete tick.
    fn step(&mut self, inputs: TickInputs) -> Result<StepOutputs, CodecError>;
    /// Fills the node-specific counters of its report.
    fn report(&self, _report: &mut NodeReport) {}
    /// The map owner's snapshot.
    fn snapshot(&self) -> Option<MapSnapshot> {
        None
    }
}

fn missing(channel: Channel) -> CodecError {
    CodecError::Body { kind: channel.suffix(), message: "missing input".into() }
}

/// The configuration and world a node resolves from the launcher's [`TrialSpec`].
fn load(spec: &TrialSpec, node: &'static str) -> Result<(TrialConfig, Arc<World>), TransportError> {
    let config = spec.config().map_err(|e| TransportError::Setup { node, message: e.to_string() })?;
    let world = resolve_world(&config.world, FreeRule::MapServer)
        .map_err(|e| TransportError::Setup { node, message: format!("world {}: {e}", config.world) })?
        .world;
    Ok((config, Arc::new(world)))
}

/// `explore-sensor`: truth → scan.
pub struct SensorChain {
    auth: TrialAuth,
    sensor: SensorNode,
}

impl SensorChain {
    pub fn new(spec: &TrialSpec, key: TrialKey) -> Result<Self, TransportError> {
        let auth = TrialAuth::new(spec.run_id, key);
        let (config, world) = load(spec, Self::NODE.as_str())?;
        Ok(Self { auth, sensor: SensorNode::new(config.laser, world, config.seed) })
    }
}

impl ChainNode for SensorChain {
    const NODE: NodeId = NodeId::Sensor;
    const INPUTS: &'static [Channel] = &[Channel::Truth];
    const OUTPUTS: &'static [Channel] = &[Channel::Scan];

    fn auth(&self) -> &TrialAuth {
        &self.auth
    }

    fn step(&mut self, inputs: TickInputs) -> Result<StepOutputs, CodecError> {
        let truth = inputs.truth.ok_or_else(|| missing(Channel::Truth))?;
        let scan = self.sensor.step(&truth);
        let mut out = StepOutputs::default();
        out.push(Channel::Scan, &scan, &self.auth)?;
        Ok(out)
    }
}

/// `explore-slam`: scan, odometry, truth → pose estimate, map update. Owns the map.
pub struct SlamChain {
    auth: TrialAuth,
    localization: LocalizationNode,
    last_tick: Tick,
    updates_applied: u64,
}

impl SlamChain {
    pub fn new(spec: &TrialSpec, key: TrialKey) -> Result<Self, TransportError> {
        let auth = TrialAuth::new(spec.run_id, key);
        let (config, world) = load(spec, Self::NODE.as_str())?;
        let localization = config.localization_node(config.map_geometry(&world));
        Ok(Self { auth, localization, last_tick: 0, updates_applied: 0 })
    }
}

impl ChainNode for SlamChain {
    const NODE: NodeId = NodeId::Slam;
    // Truth is read only in truth mode, but awaited in both, so both modes run the same chain.
    const INPUTS: &'static [Channel] = &[Channel::Scan, Channel::Odometry, Channel::Truth];
    const OUTPUTS: &'static [Channel] = &[Channel::Pose, Channel::MapUpdate];

    fn auth(&self) -> &TrialAuth {
        &self.auth
    }

    fn step(&mut self, inputs: TickInputs) -> Result<StepOutputs, CodecError> {
        let scan = inputs.scan.ok_or_else(|| missing(Channel::Scan))?;
        let odometry = inputs.odometry.ok_or_else(|| missing(Channel::Odometry))?;
        let truth = inputs.truth.ok_or_else(|| missing(Channel::Truth))?;
        let loc = self.localization.step(&scan, &odometry, &truth);
        self.last_tick = loc.estimate.tick;
        self.updates_applied += 1;
        let mut out = StepOutputs::default();
        out.push(Channel::Pose, &loc.estimate, &self.auth)?;
        out.push(Channel::MapUpdate, &loc.map_update, &self.auth)?;
        Ok(out)
    }

    fn report(&self, report: &mut NodeReport) {
        report.localization = Some(self.localization.stats());
    }

    fn snapshot(&self) -> Option<MapSnapshot> {
        self.localization.grid().map(|g| MapSnapshot::of(g, self.last_tick, self.updates_applied))
    }
}

/// `explore-explorer`: pose estimate, map update → the tick's status, goal and path.
pub struct ExplorerChain {
    auth: TrialAuth,
    explorer: ExplorerNode,
}

impl ExplorerChain {
    pub fn new(spec: &TrialSpec, key: TrialKey) -> Result<Self, TransportError> {
        let auth = TrialAuth::new(spec.run_id, key);
        let (config, world) = load(spec, Self::NODE.as_str())?;
        let explorer = config.explorer_node(config.map_geometry(&world));
        Ok(Self { auth, explorer })
    }
}

impl ChainNode for ExplorerChain {
    const NODE: NodeId = NodeId::Explorer;
    const INPUTS: &'static [Channel] = &[Channel::Pose, Channel::MapUpdate];
    const OUTPUTS: &'static [Channel] = &[Channel::Explorer, Channel::Goal, Channel::Decision];

    fn auth(&self) -> &TrialAuth {
        &self.auth
    }

    fn step(&mut self, inputs: TickInputs) -> Result<StepOutputs, CodecError> {
        let estimate = inputs.estimate.ok_or_else(|| missing(Channel::Pose))?;
        let update = inputs.map_update.ok_or_else(|| missing(Channel::MapUpdate))?;
        let o = self.explorer.step(&estimate, &update);
        let mut out = StepOutputs::default();
        let tick = ExplorerTick { status: o.status, goal: o.goal, path: o.path };
        out.push(Channel::Explorer, &tick, &self.auth)?;
        if let Some(goal) = &tick.goal {
            out.push(Channel::Goal, goal, &self.auth)?;
        }
        if let Some(decision) = &o.decision {
            out.push(Channel::Decision, decision, &self.auth)?;
        }
        Ok(out)
    }

    fn report(&self, report: &mut NodeReport) {
        report.plans = self.explorer.plans();
        report.stuck_events = self.explorer.stuck_events();
    }
}

/// `explore-drive`: pose estimate, explorer tick → command, next truth and odometry. It starts
/// the chain (tick 0's truth and odometry) and ends it: it does not step a tick with which the
/// trial ends ([`crate::runtime::termination_at`], the rule every runtime applies).
pub struct DriveChain {
    auth: TrialAuth,
    drive: DriveNode,
    config: TrialConfig,
}

impl DriveChain {
    pub fn new(spec: &TrialSpec, key: TrialKey) -> Result<Self, TransportError> {
        let auth = TrialAuth::new(spec.run_id, key);
        let (config, world) = load(spec, Self::NODE.as_str())?;
        let drive = DriveNode::new(config.drive, config.dt_s, &world, spec.start_pose_in_world, config.seed);
        Ok(Self { auth, drive, config })
    }
}

impl ChainNode for DriveChain {
    const NODE: NodeId = NodeId::Drive;
    const INPUTS: &'static [Channel] = &[Channel::Pose, Channel::Explorer];
    const OUTPUTS: &'static [Channel] = &[Channel::Cmd, Channel::Truth, Channel::Odometry];
    const STARTS_CHAIN: bool = true;
    const FLOW_WINDOW: Option<u64> = Some(32);

    fn auth(&self) -> &TrialAuth {
        &self.auth
    }

    fn start(&mut self) -> Result<StepOutputs, CodecError> {
        let (truth, odometry) = self.drive.initial_outputs();
        let mut out = StepOutputs::default();
        out.push(Channel::Truth, &truth, &self.auth)?;
        out.push(Channel::Odometry, &odometry, &self.auth)?;
        Ok(out)
    }

    fn step(&mut self, inputs: TickInputs) -> Result<StepOutputs, CodecError> {
        let estimate = inputs.estimate.ok_or_else(|| missing(Channel::Pose))?;
        let explorer = inputs.explorer.ok_or_else(|| missing(Channel::Explorer))?;
        let mut out = StepOutputs::default();
        if termination_at(&self.config, estimate.tick, &explorer.status).is_some() {
            out.last = true;
            return Ok(out);
        }
        let moved = self.drive.step(&estimate, &explorer.status, explorer.path.as_ref());
        out.push(Channel::Cmd, &moved.command, &self.auth)?;
        out.push(Channel::Truth, &moved.true_pose, &self.auth)?;
        out.push(Channel::Odometry, &moved.odometry, &self.auth)?;
        Ok(out)
    }

    fn report(&self, report: &mut NodeReport) {
        report.blocked_moves = self.drive.blocked_moves();
    }
}
