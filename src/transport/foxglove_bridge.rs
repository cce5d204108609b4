//! `explore monitor`: every trial on a Zenoh network, bridged to one Foxglove WebSocket server.
//!
//! It finds trials by their `node/launcher` liveliness tokens (a deployed trial's launcher, an
//! in-process trial that publishes, the trials of an experiment's workers), takes each one's
//! [`TrialSpec`] from `config` and its map from `map`, follows the live keys and serves each
//! trial's view ([`FoxgloveView::namespaced`]: the topics of a recording under the trial's
//! prefix, its frames and transforms its own). Trials appear when their token does and are
//! unadvertised when it goes.
//!
//! It never slows or changes a trial: samples are copied out of Zenoh's callbacks into a bounded
//! queue that drops when full (counted), and the WebSocket server keeps a bounded queue per
//! client that drops the oldest message, so a slow client or a slow bridge costs only messages.

mod bridged_trial;

use super::{SessionOptions, TransportError, TrialKeys, open_session, zenoh_runtime};
use crate::codec::{self, CodecError, ExplorerTick, MapSnapshot, TrialSpec, Verify, WireMessage};
use crate::mapping::apply_map_update;
use crate::message::{
    Decision, MapUpdate, PoseEstimate, Scan, Termination, Tick, TrialState, TrialStatus, TruePose,
};
use crate::recording::foxglove_schema;
use crate::recording::{FoxgloveView, ViewTopic};
use bridged_trial::{Bridged, QueryError, query, split_key};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::collections::BTreeMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use zenoh::sample::SampleKind;

/// Samples waiting for the bridge; more are dropped (and counted), never waited for.
pub const MONITOR_SAMPLE_QUEUE: usize = 8192;
/// How long the bridge waits for a trial's `config` and `map` answers.
const QUERY_TIMEOUT: Duration = Duration::from_secs(5);
/// Map updates kept while a snapshot is on its way (the older ones are before it anyway).
const PENDING_UPDATES_MAX: usize = 4096;
/// The least wall time between two snapshots of one trial's map after a lost update.
const RESYNC_INTERVAL: Duration = Duration::from_secs(1);
/// The keys (after a trial's prefix) the bridge makes its views of.
const BRIDGED_SUFFIXES: [&str; 7] = ["scan", "truth", "pose", "map/update", "explorer", "decision", "status"];
/// Every trial's keys (`explore/<trial>/<robot>/…`): what the bridge subscribes to, and what a
/// monitor may subscribe to on a secured router (`deploy/zenoh/router.json5`).
const TRIAL_KEYS: &str = "explore/*/*/**";
/// The key of every trial's launcher token.
const LAUNCHER_TOKENS: &str = "explore/*/*/node/launcher";

/// What to bridge, and where.
#[derive(Debug, Clone)]
pub struct MonitorOptions {
    pub session: SessionOptions,
    /// The Foxglove server's address, `HOST:PORT` (port 0: the system chooses).
    pub foxglove_address: String,
    /// Only these trial ids; empty: every trial found.
    pub trials: Vec<String>,
    /// Wall time until the bridge stops by itself; `None`: until the stop signal.
    pub timeout: Option<Duration>,
    /// Stop at SIGINT or SIGTERM too (a command's bridge; not a test's).
    pub stop_on_signal: bool,
    /// Stop once every trial bridged is gone (and, if [`Self::trials`] names trials, each of
    /// them was bridged).
    pub once: bool,
}

/// What the bridge sees, as it happens.
#[derive(Debug, Clone, PartialEq)]
pub enum MonitorEvent {
    /// The Foxglove server is up.
    Serving { address: SocketAddr },
    /// A trial's token appeared and its spec was read: its topics are advertised.
    Bridged { trial: String, robot: String, dt_s: f64 },
    /// A trial's map snapshot arrived (`tick`: its last update; a loop closure or a lost update
    /// takes a new one).
    Snapshot { trial: String, robot: String, tick: Tick },
    /// A trial's final status.
    Finished { trial: String, robot: String, termination: Termination, tick: Tick },
    /// A trial's token went away: its topics are unadvertised.
    Gone { trial: String, robot: String },
    /// A trial's token appeared but its spec did not come (or did not decode).
    NoSpec { trial: String, robot: String, reason: String },
}

/// What a bridge did, once stopped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MonitorSummary {
    pub address: Option<SocketAddr>,
    /// Trials bridged.
    pub trials: u64,
    /// Messages handed to the Foxglove server for a subscribed client.
    pub messages: u64,
    /// Samples that did not decode, or were of another run of their trial.
    pub rejected: u64,
    /// Samples dropped because [`MONITOR_SAMPLE_QUEUE`] was full.
    pub dropped: u64,
    /// Map snapshots taken.
    pub snapshots: u64,
}

/// Why the bridge could not run.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("starting the tokio runtime: {0}")]
    Runtime(std::io::Error),
    #[error("--foxglove {address}: {reason}")]
    Foxglove { address: String, reason: String },
    #[error("subscribing to {key}: {message}")]
    Subscribe { key: String, message: String },
}

/// Control inputs of the bridge's loop, unbounded: few, and never from the trials' hot path.
enum Control {
    Token { trial: String, robot: String, alive: bool },
    Spec { trial: String, robot: String, spec: Result<TrialSpec, QueryError> },
    Snapshot { trial: String, robot: String, snapshot: Option<MapSnapshot> },
    MapSubscribed(ChannelId),
}

/// A sample of a trial's key, copied out of Zenoh's callback.
struct Data {
    trial: String,
    robot: String,
    suffix: String,
    bytes: Vec<u8>,
}

/// The bridge's state, owned by its loop.
struct Bridge {
    session: zenoh::Session,
    context: Arc<Context>,
    control: mpsc::UnboundedSender<Control>,
    trials: BTreeMap<(String, String), Bridged>,
    wanted: Vec<String>,
    /// Trial ids bridged and gone.
    ended: std::collections::BTreeSet<String>,
    summary: MonitorSummary,
}

/// Runs the bridge as `options` say until the stop signal (or the timeout), telling `on_event`
/// what it sees. Opens its own session, server and tokio runtime.
pub fn run_monitor(
    options: &MonitorOptions,
    stop: &CancellationToken,
    mut on_event: impl FnMut(&MonitorEvent),
) -> Result<MonitorSummary, MonitorError> {
    options.session.zenoh_config()?;
    let requested = resolve(&options.foxglove_address)?;
    let runtime = zenoh_runtime().map_err(MonitorError::Runtime)?;
    runtime.block_on(async {
        if options.stop_on_signal {
            super::spawn_signal_handler(stop.clone());
        }
        let context = Context::new();
        let (control, mut control_rx) = mpsc::unbounded_channel();
        let host = match requested {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let server = WebSocketServer::new()
            .context(&context)
            .name("explore monitor")
            .listener(Arc::new(MapListener { control: control.clone() }))
            .bind(host, requested.port())
            .start()
            .await
            .map_err(|e| MonitorError::Foxglove {
                address: options.foxglove_address.clone(),
                reason: e.to_string(),
            })?;
        let address = SocketAddr::new(requested.ip(), server.port());
        on_event(&MonitorEvent::Serving { address });
        let session = open_session(&options.session).await?;
        let dropped = Arc::new(AtomicU64::new(0));
        let (data, mut data_rx) = mpsc::channel::<Data>(MONITOR_SAMPLE_QUEUE);
        let counter = dropped.clone();
        let wanted = options.trials.clone();
        let samples = session
            .declare_subscriber(TRIAL_KEYS)
            .callback(move |sample| {
                let Some((trial, robot, suffix)) = split_key(sample.key_expr().as_str()) else { return };
                // Only what a view is made of, of the trials asked for: the rest (odometry,
                // commands, the experiment's keys, ...) is not even copied.
                if !BRIDGED_SUFFIXES.contains(&suffix)
                    || !(wanted.is_empty() || wanted.iter().any(|w| w == trial))
                {
                    return;
                }
                let item = Data {
                    trial: trial.into(),
                    robot: robot.into(),
                    suffix: suffix.into(),
                    bytes: sample.payload().to_bytes().into_owned(),
                };
                if data.try_send(item).is_err() {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            })
            .await
            .map_err(|e| MonitorError::Subscribe { key: TRIAL_KEYS.into(), message: e.to_string() })?;
        let tokens_control = control.clone();
        let tokens = session
            .liveliness()
            .declare_subscriber(LAUNCHER_TOKENS)
            .history(true)
            .callback(move |sample| {
                if let Some((trial, robot, _)) = split_key(sample.key_expr().as_str()) {
                    let alive = sample.kind() == SampleKind::Put;
                    let _ = tokens_control.send(Control::Token {
                        trial: trial.into(),
                        robot: robot.into(),
                        alive,
                    });
                }
            })
            .await
            .map_err(|e| MonitorError::Subscribe { key: LAUNCHER_TOKENS.into(), message: e.to_string() })?;
        let mut bridge = Bridge {
            session: session.clone(),
            context: context.clone(),
            control,
            trials: BTreeMap::new(),
            wanted: options.trials.clone(),
            ended: Default::default(),
            summary: MonitorSummary { address: Some(address), ..MonitorSummary::default() },
        };
        let timeout = async {
            match options.timeout {
                Some(t) => tokio::time::sleep(t).await,
                None => std::future::pending().await,
            }
        };
        tokio::pin!(timeout);
        loop {
            tokio::select! {
                _ = stop.cancelled() => break,
                _ = &mut timeout => break,
                Some(c) = control_rx.recv() => {
                    bridge.on_control(c, &mut on_event);
                    if options.once && bridge.all_done() {
                        break;
                    }
                }
                Some(d) = data_rx.recv() => bridge.on_data(d, &mut on_event),
            }
        }
        drop((samples, tokens));
        for trial in bridge.trials.values_mut() {
            trial.close();
        }
        let mut summary = bridge.summary;
        summary.dropped = dropped.load(Ordering::Relaxed);
        let _ = tokio::time::timeout(Duration::from_secs(2), session.close()).await;
        let shutdown = server.stop();
        let _ = tokio::time::timeout(Duration::from_secs(2), shutdown.wait()).await;
        Ok(summary)
    })
}

/// `address` as one socket address.
fn resolve(address: &str) -> Result<SocketAddr, MonitorError> {
    let bad = |reason: String| MonitorError::Foxglove { address: address.to_string(), reason };
    let mut found = address.to_socket_addrs().map_err(|e| bad(format!("not a HOST:PORT address ({e})")))?;
    found.next().ok_or_else(|| bad("it names no address".into()))
}

/// Tells the bridge when a client subscribes to a channel (a map is then sent at once).
struct MapListener {
    control: mpsc::UnboundedSender<Control>,
}

impl ServerListener for MapListener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        let _ = self.control.send(Control::MapSubscribed(channel.id()));
    }
}

impl Bridge {
    /// Whether a trial was bridged and every one is gone (each named one among them).
    fn all_done(&self) -> bool {
        !self.ended.is_empty() && self.trials.is_empty() && self.wanted.iter().all(|w| self.ended.contains(w))
    }

    fn on_control(&mut self, c: Control, on_event: &mut impl FnMut(&MonitorEvent)) {
        match c {
            Control::Token { trial, robot, alive: true } => {
                if !self.wanted.is_empty() && !self.wanted.contains(&trial) {
                    return;
                }
                let id = (trial.clone(), robot.clone());
                if self.trials.contains_key(&id) {
                    return;
                }
                let Ok(keys) = TrialKeys::new(&trial, &robot) else { return };
                self.query_spec(&keys);
                self.trials.insert(id, Bridged::new(keys));
            }
            Control::Token { trial, robot, alive: false } => {
                if let Some(mut t) = self.trials.remove(&(trial.clone(), robot.clone())) {
                    t.close();
                    self.ended.insert(trial.clone());
                    on_event(&MonitorEvent::Gone { trial, robot });
                }
            }
            Control::Spec { trial, robot, spec } => {
                let Some(t) = self.trials.get_mut(&(trial.clone(), robot.clone())) else { return };
                let config_key = t.keys.config();
                let dt_s = spec.and_then(|s| {
                    s.config()
                        .map(|c| (s.run_id, c.dt_s))
                        .map_err(|source| QueryError::Decode { key: config_key, source })
                });
                match dt_s {
                    Ok((run_id, dt_s)) => {
                        let view = FoxgloveView::namespaced(&t.keys, dt_s);
                        for topic in ViewTopic::ALL {
                            let name = view.topic(topic);
                            let text = foxglove_schema(topic.schema_name())
                                .map(|s| s.to_string())
                                .unwrap_or_default();
                            let channel = self
                                .context
                                .channel_builder(name)
                                .message_encoding("json")
                                .schema(Schema::new(topic.schema_name(), "jsonschema", text.into_bytes()))
                                .build_raw();
                            if let Ok(channel) = channel {
                                t.channels.insert(topic, channel);
                            }
                        }
                        t.view = Some(view);
                        t.run_id = Some(run_id);
                        t.snapshot_pending = true;
                        self.summary.trials += 1;
                        let keys = t.keys.clone();
                        self.query_snapshot(&keys);
                        on_event(&MonitorEvent::Bridged { trial, robot, dt_s });
                    }
                    Err(e) => on_event(&MonitorEvent::NoSpec { trial, robot, reason: e.to_string() }),
                }
            }
            Control::Snapshot { trial, robot, snapshot } => {
                let id = (trial.clone(), robot.clone());
                let Some(t) = self.trials.get_mut(&id) else { return };
                t.snapshot_pending = false;
                let Some(grid) = snapshot.as_ref().and_then(MapSnapshot::to_grid) else { return };
                let Some(s) = snapshot else { return };
                t.grid = Some(grid);
                t.applied_through = (s.updates_applied > 0).then_some(s.tick);
                let waited = t.pending_decision_messages();
                let pending: Vec<MapUpdate> = t.pending_updates.drain(..).collect();
                self.log_all(&id, waited);
                self.summary.snapshots += 1;
                on_event(&MonitorEvent::Snapshot { trial, robot, tick: s.tick });
                for u in pending {
                    if self.apply_update(&id, u) {
                        break;
                    }
                }
                self.send_map_now(&id);
            }
            Control::MapSubscribed(channel) => {
                let found = self.trials.iter().find_map(|(id, t)| {
                    t.channels.get(&ViewTopic::Map).filter(|c| c.id() == channel).map(|_| id.clone())
                });
                if let Some(id) = found {
                    self.send_map_now(&id);
                }
            }
        }
    }

    fn query_spec(&self, keys: &TrialKeys) {
        let (session, control, keys) = (self.session.clone(), self.control.clone(), keys.clone());
        tokio::spawn(async move {
            let spec = query::<TrialSpec>(&session, &keys.config()).await;
            let spec = spec.and_then(|s| s.ok_or(QueryError::NoAnswer { key: keys.config() }));
            let _ = control.send(Control::Spec { trial: keys.trial, robot: keys.robot, spec });
        });
    }

    fn query_snapshot(&mut self, keys: &TrialKeys) {
        if let Some(t) = self.trials.get_mut(&(keys.trial.clone(), keys.robot.clone())) {
            t.last_snapshot_query = Some(std::time::Instant::now());
        }
        let (session, control, keys) = (self.session.clone(), self.control.clone(), keys.clone());
        tokio::spawn(async move {
            let snapshot = query::<MapSnapshot>(&session, &keys.map()).await.ok().flatten();
            let _ = control.send(Control::Snapshot { trial: keys.trial, robot: keys.robot, snapshot });
        });
    }

    fn on_data(&mut self, d: Data, on_event: &mut impl FnMut(&MonitorEvent)) {
        let id = (d.trial, d.robot);
        let Some(t) = self.trials.get_mut(&id) else { return };
        let (Some(run_id), Some(_)) = (t.run_id, &t.view) else { return };
        let result = match d.suffix.as_str() {
            "scan" => self.on_wire::<Scan>(&id, run_id, &d.bytes, |t, s| {
                (ViewTopic::Scan, t.view_ref().scan(s.tick, s))
            }),
            "truth" => self.on_wire::<TruePose>(&id, run_id, &d.bytes, |t, p| {
                t.truth = Some(p.true_pose_in_world);
                (ViewTopic::Truth, t.view_ref().truth(p.tick, p.true_pose_in_world))
            }),
            "pose" => {
                let r = self.on_wire::<PoseEstimate>(&id, run_id, &d.bytes, |t, p| {
                    t.estimate = p.pose_in_map;
                    (ViewTopic::Pose, t.view_ref().pose(p.tick, p.pose_in_map))
                });
                if let (Ok(Some(tick)), Some(t)) = (&r, self.trials.get(&id)) {
                    let bytes = t.view_ref().transforms(*tick, t.estimate, t.truth.unwrap_or(t.estimate));
                    let channel = t.channels.get(&ViewTopic::Tf).cloned();
                    self.log(channel, *tick, &id, bytes);
                }
                r
            }
            "explorer" => {
                let decoded = codec::decode::<ExplorerTick>(&d.bytes, Some(run_id), Verify::Unchecked);
                match decoded {
                    Ok((_, e)) => {
                        let tick = e.status.tick;
                        let t = &self.trials[&id];
                        let goal = e.goal.as_ref().map(|g| t.view_ref().goal(tick, t.estimate, g));
                        let path = e.path.as_ref().map(|p| t.view_ref().path(tick, p));
                        let (gc, pc) = (
                            t.channels.get(&ViewTopic::Goal).cloned(),
                            t.channels.get(&ViewTopic::Path).cloned(),
                        );
                        if let Some(goal) = goal {
                            self.log(gc, tick, &id, goal);
                        }
                        if let Some(path) = path {
                            self.log(pc, tick, &id, path);
                        }
                        Ok(Some(tick))
                    }
                    Err(e) => Err(e),
                }
            }
            "decision" => match codec::decode::<Decision>(&d.bytes, Some(run_id), Verify::Unchecked) {
                Ok((_, dec)) => {
                    let tick = dec.tick;
                    let messages = self.trials.get_mut(&id).map(|t| t.decision_messages(dec));
                    self.log_all(&id, messages.unwrap_or_default());
                    Ok(Some(tick))
                }
                Err(e) => Err(e),
            },
            "status" => {
                let decoded = codec::decode::<TrialStatus>(&d.bytes, Some(run_id), Verify::Unchecked);
                match decoded {
                    Ok((_, s)) => {
                        let t = &self.trials[&id];
                        let bytes = t.view_ref().status(s.tick, &s);
                        let channel = t.channels.get(&ViewTopic::Status).cloned();
                        self.log(channel, s.tick, &id, bytes);
                        if let TrialState::Finished(termination) = s.state {
                            self.send_map_now(&id);
                            let (trial, robot) = id.clone();
                            on_event(&MonitorEvent::Finished { trial, robot, termination, tick: s.tick });
                        }
                        Ok(Some(s.tick))
                    }
                    Err(e) => Err(e),
                }
            }
            "map/update" => match codec::decode::<MapUpdate>(&d.bytes, Some(run_id), Verify::Unchecked) {
                Ok((_, u)) => {
                    let tick = u.tick;
                    self.on_update(&id, u);
                    Ok(Some(tick))
                }
                Err(e) => Err(e),
            },
            _ => Ok(None),
        };
        if result.is_err() {
            self.summary.rejected += 1;
        }
    }

    /// Decodes a wire message of trial `id` and logs what `view` makes of it on its topic;
    /// returns its tick.
    fn on_wire<M: WireMessage>(
        &mut self,
        id: &(String, String),
        run_id: u64,
        bytes: &[u8],
        view: impl FnOnce(&mut Bridged, &M) -> (ViewTopic, Result<Vec<u8>, serde_json::Error>),
    ) -> Result<Option<Tick>, CodecError> {
        let (_, message) = codec::decode::<M>(bytes, Some(run_id), Verify::Unchecked)?;
        let tick = message.wire_tick();
        let Some(t) = self.trials.get_mut(id) else { return Ok(None) };
        let (topic, json) = view(t, &message);
        let channel = t.channels.get(&topic).cloned();
        self.log(channel, tick, id, json);
        Ok(Some(tick))
    }

    /// Logs each message on its topic's channel of trial `id`.
    fn log_all(&mut self, id: &(String, String), messages: Vec<(ViewTopic, Tick, Vec<u8>)>) {
        for (topic, tick, bytes) in messages {
            let channel = self.trials.get(id).and_then(|t| t.channels.get(&topic).cloned());
            self.log(channel, tick, id, Ok(bytes));
        }
    }

    /// Logs `json` on `channel` stamped with `tick`'s sim time, if a client subscribed to it.
    fn log(
        &mut self,
        channel: Option<Arc<RawChannel>>,
        tick: Tick,
        id: &(String, String),
        json: Result<Vec<u8>, serde_json::Error>,
    ) {
        let (Some(channel), Ok(bytes)) = (channel, json) else { return };
        let Some(view) = self.trials.get(id).and_then(|t| t.view.as_ref()) else { return };
        if channel.has_sinks() {
            channel.log_with_meta(&bytes, PartialMetadata::with_log_time(view.time_ns(tick)));
            self.summary.messages += 1;
        }
    }

    fn on_update(&mut self, id: &(String, String), u: MapUpdate) {
        let Some(t) = self.trials.get_mut(id) else { return };
        if t.snapshot_pending || t.grid.is_none() {
            if t.pending_updates.len() >= PENDING_UPDATES_MAX {
                t.pending_updates.pop_front();
            }
            t.pending_updates.push_back(u);
            return;
        }
        let tick = u.tick;
        self.apply_update(id, u);
        let Some(t) = self.trials.get(id) else { return };
        if t.view.as_ref().is_some_and(|v| v.map_period_due(tick)) {
            self.send_map_now(id);
        }
    }

    /// Applies one update to trial `id`'s grid; a rebase or a gap (a lost update) asks for a new
    /// snapshot instead. Returns whether it asked.
    fn apply_update(&mut self, id: &(String, String), u: MapUpdate) -> bool {
        let Some(t) = self.trials.get_mut(id) else { return false };
        if t.stale {
            return self.resync(id);
        }
        let Some(grid) = t.grid.as_mut() else { return false };
        if t.applied_through.is_some_and(|a| u.tick <= a) {
            return false;
        }
        let gap = t.applied_through.is_some_and(|a| u.tick > a + 1);
        if gap || !u.rebase.is_empty() {
            t.stale = true;
            return self.resync(id);
        }
        apply_map_update(grid, &u, |_| {});
        t.applied_through = Some(u.tick);
        false
    }

    /// Asks for a new snapshot of a stale map, at most every [`RESYNC_INTERVAL`] (a trial far
    /// faster than the bridge would otherwise be asked for its whole map at every lost update;
    /// meanwhile the view shows the map as it was). Returns whether it asked.
    fn resync(&mut self, id: &(String, String)) -> bool {
        let Some(t) = self.trials.get_mut(id) else { return false };
        if t.last_snapshot_query.is_some_and(|q| q.elapsed() < RESYNC_INTERVAL) {
            return false;
        }
        t.stale = false;
        t.snapshot_pending = true;
        t.pending_updates.clear();
        let keys = t.keys.clone();
        self.query_snapshot(&keys);
        true
    }

    /// Sends trial `id`'s map now, if a client subscribed to it and a cell is observed.
    fn send_map_now(&mut self, id: &(String, String)) {
        let Some(t) = self.trials.get(id) else { return };
        let (Some(grid), Some(view)) = (&t.grid, &t.view) else { return };
        let tick = t.applied_through.unwrap_or(0);
        let channel = t.channels.get(&ViewTopic::Map).cloned();
        if !channel.as_ref().is_some_and(|c| c.has_sinks()) {
            return;
        }
        if let Ok(Some(bytes)) = view.map(tick, grid) {
            self.log(channel, tick, id, Ok(bytes));
        }
    }
}
