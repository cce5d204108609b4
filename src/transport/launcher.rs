//! The launcher's side of a deployed trial: serve the specification, wait for the nodes, start
//! the chain, record every tick in order, detect a stall or a lost node, collect the final
//! reports and build the same [`TrialResult`] as the in-process runtime.

use super::lockstep::TickBuffer;
use super::node_loop::{
    Incoming, declare_err, monitor_publisher, publisher, put, shutdown_bounded, subscribe_into,
    watch_node_tokens,
};
use super::node_reports::{collect_reports, unresponsive_node};
use super::{Channel, NodeId, NodeList, Peer, TransportError, TrialKeys};
use crate::codec::{
    self, Authenticated, CodecError, ExplorerTick, LatencySummary, NodeReport, RejectCounts, StartSignal,
    StatusJson, TrialAuth, TrialKey, TrialSpec, decode_authenticated,
};
use crate::config::TrialConfig;
use crate::grid::ReflectionGrid;
use crate::mapping::MapReplica;
use crate::message::{
    MapUpdate, PoseEstimate, Termination, Tick, TrialState, TrialStatus, TruePose, VelocityCommand,
};
use crate::runtime::{NodeCounters, NodeTiming, TrialRecord, TrialResult, TrialSetup};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::hash::{BuildHasher, Hasher};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tokio_util::sync::CancellationToken;
use zenoh::Session;

/// Names, key and bounds of a deployed trial.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    pub trial: String,
    pub robot: String,
    /// What every payload of the trial is sealed with; the nodes must hold the same key.
    pub key: TrialKey,
    /// How long the nodes may take to join.
    pub start_timeout: Duration,
    /// A chain that records no tick for this long has stalled.
    pub stall_timeout: Duration,
    /// How long to wait for the nodes' final reports.
    pub report_timeout: Duration,
    pub queue_capacity: usize,
}

impl LaunchOptions {
    pub fn new(trial: &str, robot: &str, key: TrialKey) -> Self {
        Self {
            trial: trial.into(),
            robot: robot.into(),
            key,
            start_timeout: Duration::from_secs(30),
            stall_timeout: Duration::from_secs(30),
            report_timeout: Duration::from_secs(5),
            queue_capacity: 4096,
        }
    }
}

/// Tells the launcher about node processes that ended (the launcher itself starts none).
pub trait NodeSupervisor {
    /// A node whose process exited, and how.
    fn exited(&mut self) -> Option<(NodeId, String)>;
}

/// What the deployment measured, besides the trial's own result (`deploy.json`).
#[derive(Debug, Clone, Serialize)]
pub struct DeployReport {
    pub trial: String,
    pub robot: String,
    pub run_id: u64,
    pub ticks: u64,
    pub wall_time_s: f64,
    pub ticks_per_s: f64,
    /// Payload bytes per tick on the chain keys and `status` (Zenoh's own framing not counted).
    pub payload_bytes_per_tick: f64,
    pub payload_bytes_by_key: BTreeMap<String, u64>,
    /// From a scan's send time to the send time of the drive command of the same tick.
    pub scan_to_cmd_latency: LatencySummary,
    /// The same over the ticks in which the explorer did not plan (chose no new goal): the
    /// chain's own latency, without a plan's time on the critical path.
    pub scan_to_cmd_latency_no_plan: LatencySummary,
    /// Payloads the launcher rejected.
    pub launcher_rejected: RejectCounts,
    pub nodes: BTreeMap<NodeId, NodeReport>,
}

pub struct DeployOutcome {
    pub result: TrialResult,
    pub report: DeployReport,
}

/// A deployed trial that could not run to its end (a node lost or stalled, no final report, the
/// session gone, an interrupt): the error, and the result of the ticks recorded until then
/// (termination `error`, the error as its detail; `None` if not one tick was recorded, as when
/// the nodes never came up).
#[derive(thiserror::Error)]
#[error("{error}")]
pub struct DeployFailure {
    #[source]
    pub error: TransportError,
    pub partial: Option<Box<TrialResult>>,
}

impl std::fmt::Debug for DeployFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ticks = self.partial.as_ref().map(|r| r.summary.ticks);
        f.debug_struct("DeployFailure").field("error", &self.error).field("partial_ticks", &ticks).finish()
    }
}

impl From<TransportError> for DeployFailure {
    fn from(error: TransportError) -> Self {
        Self { error, partial: None }
    }
}

/// A fresh random run id.
pub fn new_run_id() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(codec::unix_time_ns());
    h.write_u32(std::process::id());
    h.finish()
}

#[derive(Default)]
struct Pending {
    truth: Option<TruePose>,
    estimate: Option<PoseEstimate>,
    map_update: Option<MapUpdate>,
    explorer: Option<ExplorerTick>,
}

impl Pending {
    fn complete(&self) -> bool {
        self.truth.is_some()
            && self.estimate.is_some()
            && self.map_update.is_some()
            && self.explorer.is_some()
    }
}

struct Books {
    auth: TrialAuth,
    pending: TickBuffer<Pending>,
    scan_sent_ns: HashMap<Tick, u64>,
    cmd_sent_ns: HashMap<Tick, u64>,
    /// Scan → command latency by tick.
    latencies_us: Vec<(Tick, f64)>,
    /// The ticks in which the explorer chose a new goal (planned).
    plan_ticks: std::collections::HashSet<Tick>,
    bytes: BTreeMap<String, u64>,
    rejected: RejectCounts,
    /// The drive's commands received and not yet fed to the run digest.
    commands: Vec<VelocityCommand>,
}

impl Books {
    fn reject(&mut self, key: &str, e: &CodecError) {
        self.rejected.count(e);
        tracing::warn!(key, error = %e, "launcher rejected payload");
    }

    fn pair_latency(&mut self, tick: Tick) {
        if let (Some(s), Some(c)) = (self.scan_sent_ns.get(&tick), self.cmd_sent_ns.get(&tick)) {
            self.latencies_us.push((tick, c.saturating_sub(*s) as f64 / 1e3));
            self.scan_sent_ns.remove(&tick);
            self.cmd_sent_ns.remove(&tick);
        }
    }

    /// Files a chain payload.
    fn accept(&mut self, keys: &TrialKeys, channel: Channel, bytes: &[u8]) {
        let key = keys.channel(channel);
        *self.bytes.entry(channel.suffix().to_string()).or_default() += bytes.len() as u64;
        let run_id = self.auth.run_id;
        let payload = match self.auth.authenticate(bytes) {
            Ok(p) if p.header.run_id == run_id => p,
            Ok(p) => {
                return self.reject(&key, &CodecError::OtherRun { found: p.header.run_id, expected: run_id });
            }
            Err(e) => return self.reject(&key, &e),
        };
        let header = payload.header;
        match channel {
            Channel::Scan => {
                self.scan_sent_ns.entry(header.tick).or_insert(header.sent_unix_ns);
                return self.pair_latency(header.tick);
            }
            Channel::Cmd => {
                match decode_authenticated::<VelocityCommand>(&payload, Some(run_id)) {
                    Ok((_, command)) => self.commands.push(command),
                    Err(e) => return self.reject(&key, &e),
                }
                self.cmd_sent_ns.entry(header.tick).or_insert(header.sent_unix_ns);
                return self.pair_latency(header.tick);
            }
            Channel::Odometry | Channel::Goal => return,
            _ => {}
        }
        let Ok(slot) = self.pending.slot(header.tick) else {
            self.rejected.stale += 1;
            return;
        };
        let fresh = match channel {
            Channel::Truth => fill(&mut slot.truth, &payload, run_id),
            Channel::Pose => fill(&mut slot.estimate, &payload, run_id),
            Channel::MapUpdate => fill(&mut slot.map_update, &payload, run_id),
            Channel::Explorer => fill(&mut slot.explorer, &payload, run_id),
            _ => Ok(true),
        };
        match fresh {
            Ok(true) => {}
            Ok(false) => self.rejected.duplicate += 1,
            Err(e) => self.reject(&key, &e),
        }
    }

    /// The node whose output for the next tick is missing first, in chain order.
    fn missing(&self) -> (&'static str, &'static str) {
        let tick = self.pending.next_tick();
        let p = self.pending.peek_next();
        if p.is_none_or(|p| p.truth.is_none()) {
            ("drive", "truth")
        } else if !self.scan_sent_ns.contains_key(&tick) && p.is_some_and(|p| p.estimate.is_none()) {
            ("sensor", "scan")
        } else if p.is_some_and(|p| p.estimate.is_none()) {
            ("slam", "pose")
        } else if p.is_some_and(|p| p.map_update.is_none()) {
            ("slam", "map/update")
        } else {
            ("explorer", "explorer")
        }
    }
}

fn fill<M: codec::WireMessage>(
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

/// Runs a deployed trial whose nodes run elsewhere (started by the caller, by hand, or on other
/// machines): serves the [`TrialSpec`] on `…/config`, waits for the four liveliness tokens,
/// publishes the start signal, records each tick in order, publishes `status` (bincode and JSON)
/// per tick and collects the nodes' final reports.
#[allow(clippy::too_many_arguments)]
pub async fn run_launcher(
    session: &Session,
    config: &TrialConfig,
    setup: &TrialSetup,
    options: &LaunchOptions,
    supervisor: &mut dyn NodeSupervisor,
    cancel: CancellationToken,
    mut on_status: impl FnMut(&TrialStatus),
) -> Result<DeployOutcome, DeployFailure> {
    let keys = TrialKeys::new(&options.trial, &options.robot).map_err(TransportError::Keys)?;
    let run_id = new_run_id();
    let auth = TrialAuth::new(run_id, options.key.clone());
    let spec = TrialSpec::new(run_id, &options.trial, &options.robot, setup.start, config);
    let spec_bytes =
        auth.encode(&spec).map_err(|source| TransportError::Payload { key: keys.config(), source })?;
    let stop = cancel.child_token();
    let mut tasks = JoinSet::new();

    let config_key = keys.config();
    let queryable =
        session.declare_queryable(config_key.clone()).await.map_err(declare_err("queryable", &config_key))?;
    {
        let stop = stop.clone();
        tasks.spawn(async move {
            loop {
                tokio::select! {
                    _ = stop.cancelled() => break,
                    q = queryable.recv_async() => {
                        let Ok(q) = q else { break };
                        if let Err(e) = q.reply(q.key_expr().clone(), spec_bytes.clone()).await {
                            tracing::warn!(error = %e, "config reply failed");
                        }
                    }
                }
            }
        });
    }
    let (tx, mut rx) = mpsc::channel(options.queue_capacity.max(1));
    let mut subscribers = Vec::with_capacity(Channel::CHAIN.len());
    for ch in Channel::CHAIN {
        subscribers.push(subscribe_into(session, &keys.channel(ch), ch, tx.clone()).await?);
    }
    watch_node_tokens(session, &keys, &mut tasks, tx.clone(), stop.clone()).await?;
    drop(tx);
    let status_pub = publisher(session, &keys.channel(Channel::Status)).await?;
    let json_pub = monitor_publisher(session, &keys.channel(Channel::StatusJson)).await?;
    let start_pub = publisher(session, &keys.channel(Channel::Start)).await?;
    let token_key = keys.node_token("launcher");
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(declare_err("liveliness token", &token_key))?;

    let outcome = drive_trial(
        session,
        &keys,
        config,
        setup,
        options,
        supervisor,
        &cancel,
        &auth,
        &mut rx,
        [&status_pub, &json_pub, &start_pub],
        &mut on_status,
    )
    .await;
    drop(token);
    drop(subscribers);
    stop.cancel();
    shutdown_bounded(tasks).await;
    outcome
}

#[allow(clippy::too_many_arguments)]
async fn drive_trial(
    session: &Session,
    keys: &TrialKeys,
    config: &TrialConfig,
    setup: &TrialSetup,
    options: &LaunchOptions,
    supervisor: &mut dyn NodeSupervisor,
    cancel: &CancellationToken,
    auth: &TrialAuth,
    rx: &mut mpsc::Receiver<Incoming>,
    [status_pub, json_pub, start_pub]: [&zenoh::pubsub::Publisher<'static>; 3],
    on_status: &mut impl FnMut(&TrialStatus),
) -> Result<DeployOutcome, DeployFailure> {
    let t_open = Instant::now();
    let mut alive = BTreeSet::new();
    let run_id = auth.run_id;
    let mut books = Books {
        auth: auth.clone(),
        pending: TickBuffer::new(u64::MAX / 2),
        scan_sent_ns: HashMap::new(),
        cmd_sent_ns: HashMap::new(),
        latencies_us: Vec::new(),
        plan_ticks: Default::default(),
        bytes: BTreeMap::new(),
        rejected: RejectCounts::default(),
        commands: Vec::new(),
    };
    let mut record = TrialRecord::new(config, setup);
    let mut replica = MapReplica::new(
        ReflectionGrid::new(config.map_geometry(&setup.world)),
        config.localization.keeps_scan_history(),
    );
    let mut goal_in_map = None;
    let mut started: Option<Instant> = None;
    let mut last_progress = Instant::now();
    let mut poll = tokio::time::interval(Duration::from_millis(50));
    // Every way out of the loop but the trial's end is an error; the ticks recorded until then
    // still make a (partial) result.
    let ended: Result<Termination, TransportError> = async {
        Ok('run: loop {
            let incoming = tokio::select! {
                _ = cancel.cancelled() => return Err(TransportError::Interrupted),
                _ = poll.tick() => None,
                m = rx.recv() => match m {
                    Some(m) => Some(m),
                    None => return Err(TransportError::PeerLost { peer: Peer::Session, tick: books.pending.next_tick() }),
                },
            };
            if let Some((node, status)) = supervisor.exited() {
                return Err(TransportError::NodeExited { node, status, tick: books.pending.next_tick() });
            }
            match incoming {
                None => {}
                Some(Incoming::Token { key, alive: up }) => {
                    let Some(node) = keys.token_node(&key).and_then(NodeId::from_name) else { continue };
                    if up {
                        alive.insert(node);
                    } else {
                        return Err(TransportError::PeerLost { peer: Peer::Node(node), tick: books.pending.next_tick() });
                    }
                }
                Some(Incoming::Sample { channel, bytes }) => {
                    books.accept(keys, channel, &bytes);
                    for command in books.commands.drain(..) {
                        record.digest().add_command(&command);
                    }
                    while books.pending.peek_next().is_some_and(Pending::complete) {
                        let (_, p) = books.pending.take_next();
                        let (Some(truth), Some(estimate), Some(update), Some(explorer)) =
                            (p.truth, p.estimate, p.map_update, p.explorer)
                        else {
                            unreachable!("complete() checked every slot");
                        };
                        replica.apply(&update, |_| {});
                        if let Some(g) = &explorer.goal {
                            goal_in_map = Some(g.goal_in_map);
                            books.plan_ticks.insert(truth.tick);
                        }
                        let status = record.record_tick(
                            &truth,
                            &estimate,
                            explorer.goal.as_ref(),
                            &explorer.status,
                            replica.grid(),
                        );
                        record.digest().add_tick(
                            &estimate,
                            &update,
                            &explorer.status,
                            explorer.goal.as_ref(),
                            explorer.path.as_ref(),
                        );
                        last_progress = Instant::now();
                        let json = StatusJson {
                            trial: keys.trial.clone(),
                            robot: keys.robot.clone(),
                            run_id,
                            pose_in_map: estimate.pose_in_map,
                            goal_in_map,
                            status,
                        };
                        let bytes = auth.encode(&status).map_err(|source| TransportError::Payload {
                            key: keys.channel(Channel::Status),
                            source,
                        })?;
                        *books.bytes.entry("status".into()).or_default() += bytes.len() as u64;
                        put(status_pub, bytes).await?;
                        put(json_pub, serde_json::to_vec(&json).unwrap_or_default()).await?;
                        on_status(&status);
                        if let TrialState::Finished(t) = status.state {
                            break 'run t;
                        }
                    }
                }
                Some(Incoming::Query { .. }) => {}
            }
            match started {
                None if NodeId::ALL.iter().all(|n| alive.contains(n)) => {
                    let signal = StartSignal { nodes: NodeId::ALL.len() as u32 };
                    let bytes = auth.encode(&signal).map_err(|source| TransportError::Payload {
                        key: keys.channel(Channel::Start),
                        source,
                    })?;
                    put(start_pub, bytes).await?;
                    tracing::info!(prefix = keys.prefix(), "all nodes up; chain started");
                    started = Some(Instant::now());
                    last_progress = Instant::now();
                }
                None if t_open.elapsed() > options.start_timeout => {
                    let missing = NodeList(NodeId::ALL.into_iter().filter(|n| !alive.contains(n)).collect());
                    return Err(TransportError::StartTimeout {
                        missing,
                        waited_s: t_open.elapsed().as_secs_f64(),
                    });
                }
                Some(_) if last_progress.elapsed() > options.stall_timeout => {
                    let (node, missing) = match unresponsive_node(session, keys, auth).await {
                        Some(node) => node,
                        None => books.missing(),
                    };
                    return Err(TransportError::Stall {
                        node,
                        missing,
                        tick: books.pending.next_tick(),
                        waited_s: last_progress.elapsed().as_secs_f64(),
                    });
                }
                _ => {}
            }
        })
    }
    .await;
    let wall_time_s = started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let failed = |error: TransportError, record: TrialRecord, replica: MapReplica| {
        let partial = record.has_ticks().then(|| {
            let detail = error.to_string();
            Box::new(record.finish_failed(replica.into_grid(), NodeCounters::default(), wall_time_s, detail))
        });
        DeployFailure { error, partial }
    };
    let termination = match ended {
        Ok(t) => t,
        Err(e) => return Err(failed(e, record, replica)),
    };
    let reports = match collect_reports(session, keys, auth, options.report_timeout).await {
        Ok(r) => r,
        Err(e) => return Err(failed(e, record, replica)),
    };
    let ticks = books.pending.next_tick();
    let timing = |node: NodeId| {
        reports.get(&node).map(|r| NodeTiming {
            total_ms: r.step_total_ms,
            mean_per_tick_ms: if ticks > 0 { r.step_total_ms / ticks as f64 } else { 0.0 },
            max_ms: r.step_max_ms,
            plan_ms: None,
        })
    };
    let timing_ms = NodeId::ALL
        .into_iter()
        .filter_map(|node| timing(node).map(|t| (node.timing_label().to_string(), t)))
        .collect();
    let counters = NodeCounters {
        plans: reports.get(&NodeId::Explorer).map_or(0, |r| r.plans),
        blocked_moves: reports.get(&NodeId::Drive).map_or(0, |r| r.blocked_moves),
        stuck_events: reports.get(&NodeId::Explorer).map_or(0, |r| r.stuck_events),
        localization: reports.get(&NodeId::Slam).and_then(|r| r.localization.clone()).unwrap_or_default(),
        timing_ms,
    };
    let result = record.finish(termination, replica.into_grid(), counters, wall_time_s);
    let total_bytes: u64 = books.bytes.values().sum();
    let report = DeployReport {
        trial: keys.trial.clone(),
        robot: keys.robot.clone(),
        run_id,
        ticks,
        wall_time_s,
        ticks_per_s: ticks as f64 / wall_time_s.max(1e-9),
        payload_bytes_per_tick: total_bytes as f64 / ticks.max(1) as f64,
        payload_bytes_by_key: books.bytes,
        scan_to_cmd_latency: LatencySummary::of(
            &mut books.latencies_us.iter().map(|&(_, us)| us).collect::<Vec<_>>(),
        ),
        scan_to_cmd_latency_no_plan: LatencySummary::of(
            &mut books
                .latencies_us
                .iter()
                .filter(|(tick, _)| !books.plan_ticks.contains(tick))
                .map(|&(_, us)| us)
                .collect::<Vec<_>>(),
        ),
        launcher_rejected: books.rejected,
        nodes: reports,
    };
    Ok(DeployOutcome { result, report })
}
