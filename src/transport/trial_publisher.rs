//! [`TrialPublisher`]: an in-process trial's messages on the keys a deployed trial uses, so that
//! `explore watch`, `explore monitor` and any other monitor see it as they see a deployed one.
//!
//! It publishes what the deployed nodes publish (truth, odom, scan, pose, map update, explorer
//! tick, goal, decision, command, status and its JSON), declares the `node/launcher` token and
//! serves `config` (the [`TrialSpec`]) and `map` (a [`MapSnapshot`] of the trial's grid). It
//! never slows or changes the trial: every key drops under congestion (but for the final status,
//! sent after the trial ended), nothing is encoded until
//! a monitor asks for the trial's `config` or `map` or Zenoh reports a subscriber to that key,
//! and queries wait, in a bounded queue, for the trial's thread to answer
//! them between two ticks.

use super::node_loop::declare_err;
use super::{
    Channel, DeployError, RouterEndpoint, TransportError, TrialKeys, open_trial_session, zenoh_runtime,
};
use crate::codec::{ExplorerTick, MapSnapshot, StatusJson, TrialAuth, TrialKey, TrialSpec, WireMessage};
use crate::geometry::WorldPoint;
use crate::message::TrialState;
use crate::runtime::{TickMessages, TickObserver};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};

/// Queries (`config`, `map`) waiting for the trial's thread; more are dropped, unanswered (their
/// querier times out), so a flood of queries never grows memory or slows the trial.
pub const PUBLISHER_QUERY_QUEUE: usize = 16;

/// How long [`TrialPublisher::finish`] waits, when someone subscribed, for the last tick's
/// messages to leave before the token goes.
const FINISH_LINGER: std::time::Duration = std::time::Duration::from_millis(200);

/// The keys published, in the order a tick's messages go out (the deployed chain's order).
const PUBLISHED: [Channel; 11] = [
    Channel::Truth,
    Channel::Odometry,
    Channel::Scan,
    Channel::Pose,
    Channel::MapUpdate,
    Channel::Explorer,
    Channel::Goal,
    Channel::Decision,
    Channel::Cmd,
    Channel::Status,
    Channel::StatusJson,
];

/// What a publisher did, once finished.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PublishSummary {
    /// Messages put (to at least one matching subscriber).
    pub messages: u64,
    /// `config` and `map` queries answered.
    pub queries_answered: u64,
    /// Queries dropped because [`PUBLISHER_QUERY_QUEUE`] was full.
    pub queries_dropped: u64,
    /// Puts or replies that failed (the trial went on regardless).
    pub errors: u64,
}

struct KeyPublisher {
    channel: Channel,
    publisher: Publisher<'static>,
    /// Whether a subscriber matches the key now (kept by Zenoh's matching listener).
    matching: Arc<AtomicBool>,
}

enum Pending {
    Config(Query),
    Map(Query),
}

/// Publishes one in-process trial on a Zenoh session; see the module's documentation.
pub struct TrialPublisher {
    session: zenoh::Session,
    /// Whether the session is this publisher's own, to close when finished.
    owns_session: bool,
    /// The runtime that opened its own session.
    runtime: Option<tokio::runtime::Runtime>,
    keys: TrialKeys,
    auth: TrialAuth,
    spec_bytes: Vec<u8>,
    publishers: Vec<KeyPublisher>,
    queries: Receiver<Pending>,
    _queryables: Vec<Queryable<()>>,
    _token: LivelinessToken,
    goal_in_map: Option<WorldPoint>,
    /// Whether a monitor queried `config` or `map`: then every key is published.
    queried: bool,
    ticks: u64,
    summary: PublishSummary,
    dropped: Arc<std::sync::atomic::AtomicU64>,
}

impl TrialPublisher {
    /// Opens a session as a launcher does (`router`: join a router, or host one; the
    /// configuration file `zenoh_config`) and publishes the trial of `spec` on it, every payload
    /// sealed with `key`; returns the publisher and the endpoint monitors connect to.
    pub fn serve(
        router: &RouterEndpoint,
        zenoh_config: Option<&Path>,
        spec: &TrialSpec,
        key: TrialKey,
    ) -> Result<(Self, String), DeployError> {
        let runtime = zenoh_runtime().map_err(DeployError::Runtime)?;
        let (session, endpoint) = runtime.block_on(open_trial_session(router, zenoh_config, None))?;
        let mut publisher = Self::on_session(&session, spec, key)?;
        publisher.owns_session = true;
        publisher.runtime = Some(runtime);
        Ok((publisher, endpoint))
    }

    /// Publishes the trial of `spec` on an open `session` (shared by the trials of an
    /// experiment), every payload sealed with `key`; the session stays open when the publisher
    /// finishes.
    pub fn on_session(
        session: &zenoh::Session,
        spec: &TrialSpec,
        key: TrialKey,
    ) -> Result<Self, TransportError> {
        let auth = TrialAuth::new(spec.run_id, key);
        let keys = TrialKeys::new(&spec.trial, &spec.robot)
            .map_err(|e| TransportError::Config(format!("trial keys: {e}")))?;
        let mut publishers = Vec::with_capacity(PUBLISHED.len());
        for channel in PUBLISHED {
            let key = keys.channel(channel);
            // Batched, not express, but for the status: a tick's burst of messages then takes
            // a batch or two of the queue, not one each, and drops only under real congestion.
            let publisher = session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Drop)
                .express(channel == Channel::Status)
                .wait()
                .map_err(declare_err("publisher", &key))?;
            let matching = Arc::new(AtomicBool::new(false));
            let flag = matching.clone();
            publisher
                .matching_listener()
                .callback(move |status| flag.store(status.matching(), Ordering::Relaxed))
                .background()
                .wait()
                .map_err(declare_err("matching listener", &key))?;
            if let Ok(status) = publisher.matching_status().wait() {
                matching.fetch_or(status.matching(), Ordering::Relaxed);
            }
            publishers.push(KeyPublisher { channel, publisher, matching });
        }
        let (sender, queries) = sync_channel(PUBLISHER_QUERY_QUEUE);
        let dropped = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let queryable = |key: String, wrap: fn(Query) -> Pending, sender: SyncSender<Pending>| {
            let dropped = dropped.clone();
            session
                .declare_queryable(key.clone())
                .callback(move |query| {
                    if let Err(TrySendError::Full(_)) = sender.try_send(wrap(query)) {
                        dropped.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(declare_err("queryable", &key))
        };
        let queryables = vec![
            queryable(keys.config(), Pending::Config, sender.clone())?,
            queryable(keys.map(), Pending::Map, sender)?,
        ];
        let token_key = keys.node_token("launcher");
        let token = session
            .liveliness()
            .declare_token(token_key.clone())
            .wait()
            .map_err(declare_err("token", &token_key))?;
        let spec_bytes =
            auth.encode(spec).map_err(|source| TransportError::Payload { key: keys.config(), source })?;
        Ok(Self {
            session: session.clone(),
            owns_session: false,
            runtime: None,
            keys,
            auth,
            spec_bytes,
            publishers,
            queries,
            _queryables: queryables,
            _token: token,
            goal_in_map: None,
            queried: false,
            ticks: 0,
            summary: PublishSummary::default(),
            dropped,
        })
    }

    /// Blocks until something subscribes to the trial's status (`explore watch`, `explore
    /// monitor`, any subscriber of its keys), at most `limit`; whether one did. Called before
    /// the first tick, it lets a watcher see a trial from its start, whatever the time each takes
    /// to come up.
    pub fn wait_for_watcher(&self, limit: std::time::Duration) -> bool {
        let t0 = std::time::Instant::now();
        let watched = || {
            self.publishers.iter().any(|p| p.channel == Channel::Status && p.matching.load(Ordering::Relaxed))
        };
        while !watched() {
            if t0.elapsed() >= limit {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        true
    }

    /// The trial's keys.
    pub fn keys(&self) -> &TrialKeys {
        &self.keys
    }

    /// Answers the queries still waiting, withdraws the token and (if it is its own) closes the
    /// session.
    pub fn finish(mut self) -> PublishSummary {
        // The batches of the last tick go out before the token goes and the session closes, so
        // a monitor sees the final status before the trial disappears.
        if self.queried || self.publishers.iter().any(|p| p.matching.load(Ordering::Relaxed)) {
            std::thread::sleep(FINISH_LINGER);
        }
        self.summary.queries_dropped = self.dropped.load(Ordering::Relaxed);
        let summary = self.summary.clone();
        if self.owns_session {
            let _ = self.session.close().wait();
        }
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_timeout(std::time::Duration::from_secs(1));
        }
        summary
    }

    fn put(&mut self, index: usize, bytes: Vec<u8>) {
        match self.publishers[index].publisher.put(bytes).wait() {
            Ok(()) => self.summary.messages += 1,
            Err(_) => self.summary.errors += 1,
        }
    }

    fn put_wire<M: WireMessage>(&mut self, index: usize, message: &M) {
        match self.auth.encode(message) {
            Ok(bytes) => self.put(index, bytes),
            Err(_) => self.summary.errors += 1,
        }
    }

    /// The trial's last status, which says how it ended: under congestion control *block*, not
    /// dropped like the others (a monitor that misses it never learns the end; the trial is over,
    /// so waiting for the queue slows nothing of it).
    fn put_final_status(&mut self, status: &crate::message::TrialStatus) {
        let sent = self.auth.encode(status).ok().map(|bytes| {
            self.session
                .put(self.keys.channel(Channel::Status), bytes)
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
        });
        match sent {
            Some(Ok(())) => self.summary.messages += 1,
            _ => self.summary.errors += 1,
        }
    }

    fn answer(&mut self, t: &TickMessages<'_>) {
        while let Ok(pending) = self.queries.try_recv() {
            // A monitor asks before it follows the keys; Zenoh's matching status may say so
            // late (a listener), or never (a publisher in client mode does not hear of the
            // subscribers behind its router): from the first query on, every key is published.
            self.queried = true;
            let (query, bytes) = match pending {
                Pending::Config(q) => (q, Ok(self.spec_bytes.clone())),
                Pending::Map(q) => {
                    let snapshot = MapSnapshot::of(t.grid, t.true_pose.tick, self.ticks);
                    (q, self.auth.encode(&snapshot))
                }
            };
            let replied = bytes.ok().map(|b| query.reply(query.key_expr().clone(), b).wait());
            match replied {
                Some(Ok(())) => self.summary.queries_answered += 1,
                _ => self.summary.errors += 1,
            }
        }
    }
}

impl TickObserver for TrialPublisher {
    fn on_tick(&mut self, t: &TickMessages<'_>) {
        self.ticks += 1;
        if let Some(goal) = &t.explorer.goal {
            self.goal_in_map = Some(goal.goal_in_map);
        }
        for index in 0..self.publishers.len() {
            // No subscriber, no work: the trial runs as without the publisher.
            if !self.queried && !self.publishers[index].matching.load(Ordering::Relaxed) {
                continue;
            }
            match self.publishers[index].channel {
                Channel::Truth => self.put_wire(index, t.true_pose),
                Channel::Odometry => self.put_wire(index, t.odometry),
                Channel::Scan => self.put_wire(index, t.scan),
                Channel::Pose => self.put_wire(index, &t.localization.estimate),
                Channel::MapUpdate => self.put_wire(index, &t.localization.map_update),
                Channel::Explorer => {
                    let e = t.explorer;
                    let tick = ExplorerTick { status: e.status, goal: e.goal, path: e.path.clone() };
                    self.put_wire(index, &tick)
                }
                Channel::Goal => {
                    if let Some(goal) = &t.explorer.goal {
                        self.put_wire(index, goal)
                    }
                }
                Channel::Decision => {
                    if let Some(decision) = &t.explorer.decision {
                        self.put_wire(index, decision)
                    }
                }
                Channel::Cmd => {
                    if let Some(command) = t.command {
                        self.put_wire(index, command)
                    }
                }
                Channel::Status if t.status.state != TrialState::Running => self.put_final_status(t.status),
                Channel::Status => self.put_wire(index, t.status),
                Channel::StatusJson => {
                    let json = StatusJson {
                        trial: self.keys.trial.clone(),
                        robot: self.keys.robot.clone(),
                        run_id: self.auth.run_id,
                        pose_in_map: t.localization.estimate.pose_in_map,
                        goal_in_map: self.goal_in_map,
                        status: *t.status,
                    };
                    match serde_json::to_vec(&json) {
                        Ok(bytes) => self.put(index, bytes),
                        Err(_) => self.summary.errors += 1,
                    }
                }
                Channel::Start => {}
            }
        }
        self.answer(t);
    }
}
