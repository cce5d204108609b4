//! One node's process: subscribe, declare the liveliness token, act on complete ticks, answer
//! queries, exit when the trial is over or a peer is gone.

use super::chain_nodes::{ChainNode, StepOutputs, TickInputs};
use super::lockstep::{SlotRefusal, TickBuffer};
use super::{Channel, Peer, TransportError, TrialKeys};
use crate::codec::{
    self, CodecError, LatencySummary, NodeReport, RejectCounts, StartSignal, TrialAuth, TrialSpec,
    unix_time_ns,
};
use crate::message::{TrialState, TrialStatus};
use crate::trial_keys::FINAL_REPORT_PARAMETER;
use std::collections::{BTreeSet, HashMap};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tokio_util::sync::CancellationToken;
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};

/// Bounds of a node's run.
#[derive(Debug, Clone)]
pub struct NodeLoopOptions {
    /// How long to wait for the launcher's trial specification.
    pub spec_timeout: Duration,
    /// How long a node lingers after the trial finished without being asked for its report.
    pub finish_grace: Duration,
    /// Capacity of the channel from the subscribers to the node loop.
    pub queue_capacity: usize,
    /// How far ahead of the next tick a payload may be buffered.
    pub max_ticks_ahead: u64,
    /// Wait, before declaring the liveliness token, until the session is linked directly to this
    /// many peers, for at most 5 s (see `await_peer_links` in this module).
    pub await_peer_links: Option<u32>,
}

impl Default for NodeLoopOptions {
    fn default() -> Self {
        Self {
            spec_timeout: Duration::from_secs(30),
            finish_grace: Duration::from_secs(10),
            queue_capacity: 1024,
            max_ticks_ahead: 64,
            await_peer_links: None,
        }
    }
}

pub(crate) enum Incoming {
    Sample { channel: Channel, bytes: Vec<u8> },
    Token { key: String, alive: bool },
    Query { map: bool, query: Query },
}

pub(crate) fn declare_err(what: &'static str, key: &str) -> impl FnOnce(zenoh::Error) -> TransportError {
    let key = key.to_string();
    move |e| TransportError::Declare { what, key, message: e.to_string() }
}

/// Declares a subscriber on `key` whose samples go from Zenoh's receiving thread straight into
/// the loop's channel, as `channel` (a callback subscriber: no forwarding task between them, so a
/// hop of the chain costs one task wake-up instead of two; issue 16). When the channel is full the
/// callback waits there for room, as Zenoh's own FIFO handler does, so a flood on the key slows
/// its sender down instead of pushing out what the chain needs; the wait ends when the loop drops
/// its receiver. The subscription lasts as long as the returned handle.
pub(crate) async fn subscribe_into(
    session: &Session,
    key: &str,
    channel: Channel,
    tx: mpsc::Sender<Incoming>,
) -> Result<Subscriber<()>, TransportError> {
    session
        .declare_subscriber(key.to_string())
        .callback(move |s: Sample| {
            let item = Incoming::Sample { channel, bytes: s.payload().to_bytes().into_owned() };
            if let Err(mpsc::error::TrySendError::Full(item)) = tx.try_send(item) {
                // Not `blocking_send`: Zenoh runs callbacks on its runtime's threads, where tokio
                // refuses to block. A closed channel (the loop is gone) drops the sample.
                let _ = futures_executor::block_on(tx.send(item));
            }
        })
        .await
        .map_err(declare_err("subscriber", key))
}

pub(crate) async fn publisher(session: &Session, key: &str) -> Result<Publisher<'static>, TransportError> {
    session
        .declare_publisher(key.to_string())
        .congestion_control(CongestionControl::Block)
        .express(true)
        .await
        .map_err(declare_err("publisher", key))
}

/// How long a node waits for its direct peer links before it joins the trial without them.
pub const PEER_LINK_WAIT: Duration = Duration::from_secs(5);

/// Waits until `session` is linked directly to `count` peers, polling every few milliseconds, for
/// at most [`PEER_LINK_WAIT`]; returns the links it has then. The launcher starts the chain once
/// every node's token is up, so a node that declares its token only after this starts on the
/// links it will keep: Zenoh's gossip links peers shortly after they join the router, and a first
/// message routed through the router while a link to its receiver comes up is a race this avoids.
/// Without the links (a peer behind a firewall) the node joins anyway, through the router.
pub(crate) async fn await_peer_links(session: &Session, count: u32) -> u32 {
    let t0 = Instant::now();
    loop {
        let links = peer_links(session).await;
        if links >= count {
            return links;
        }
        if t0.elapsed() >= PEER_LINK_WAIT {
            tracing::warn!(links, wanted = count, "joining without every direct peer link");
            return links;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Stops the forwarding tasks, giving up after a second (a subscriber whose undeclaration
/// blocks must not keep the process alive).
pub(crate) async fn shutdown_bounded(mut tasks: JoinSet<()>) {
    if tokio::time::timeout(Duration::from_secs(1), tasks.shutdown()).await.is_err() {
        tracing::warn!("forwarding tasks did not stop within 1 s");
    }
}

/// A publisher for keys only monitors read (`goal`, `cmd`, `status/json`): a slow monitor must
/// never hold the chain back, so these drop under congestion.
pub(crate) async fn monitor_publisher(
    session: &Session,
    key: &str,
) -> Result<Publisher<'static>, TransportError> {
    session
        .declare_publisher(key.to_string())
        .congestion_control(CongestionControl::Drop)
        .express(true)
        .await
        .map_err(declare_err("publisher", key))
}

pub(crate) async fn put(publisher: &Publisher<'_>, bytes: Vec<u8>) -> Result<(), TransportError> {
    publisher.put(bytes).await.map_err(|e| TransportError::Publish {
        key: publisher.key_expr().to_string(),
        message: e.to_string(),
    })
}

/// Forwards what a subscriber or queryable receives, wrapped by `wrap`, into the loop's channel
/// until cancelled or the loop is gone.
fn forward<T, H>(
    tasks: &mut JoinSet<()>,
    handler: H,
    tx: mpsc::Sender<Incoming>,
    cancel: CancellationToken,
    wrap: impl Fn(T) -> Incoming + Send + 'static,
) where
    T: Send + 'static,
    H: std::ops::Deref<Target = FifoChannelHandler<T>> + Send + 'static,
{
    tasks.spawn(async move {
        loop {
            tokio::select! {
                _ = cancel.cancelled() => break,
                r = handler.recv_async() => {
                    let Ok(item) = r else { break };
                    if tx.send(wrap(item)).await.is_err() {
                        break;
                    }
                }
            }
        }
    });
}

/// Subscribes to the liveliness tokens of every node of the trial (with the ones already there)
/// and forwards their changes until cancelled.
pub(crate) async fn watch_node_tokens(
    session: &Session,
    keys: &TrialKeys,
    tasks: &mut JoinSet<()>,
    tx: mpsc::Sender<Incoming>,
    cancel: CancellationToken,
) -> Result<(), TransportError> {
    let tokens_key = keys.all_node_tokens();
    let tokens = session
        .liveliness()
        .declare_subscriber(tokens_key.clone())
        .history(true)
        .await
        .map_err(declare_err("liveliness subscriber", &tokens_key))?;
    forward_tokens(tasks, tokens, tx, cancel);
    Ok(())
}

/// Forwards liveliness changes (`alive` false when a token went away) until cancelled.
fn forward_tokens(
    tasks: &mut JoinSet<()>,
    sub: Subscriber<FifoChannelHandler<Sample>>,
    tx: mpsc::Sender<Incoming>,
    cancel: CancellationToken,
) {
    forward(tasks, sub, tx, cancel, |s: Sample| Incoming::Token {
        key: s.key_expr().to_string(),
        alive: s.kind() == SampleKind::Put,
    });
}

fn forward_queries(
    tasks: &mut JoinSet<()>,
    q: Queryable<FifoChannelHandler<Query>>,
    map: bool,
    tx: mpsc::Sender<Incoming>,
    cancel: CancellationToken,
) {
    forward(tasks, q, tx, cancel, move |query| Incoming::Query { map, query });
}

/// Asks the launcher for the trial specification, retrying until `timeout`; replies that fail
/// `verify` are skipped (a node checks against its trial key: a forged specification must not
/// configure it, nor hide the launcher's).
pub async fn fetch_spec(
    session: &Session,
    keys: &TrialKeys,
    timeout: Duration,
    verify: codec::Verify<'_>,
) -> Result<TrialSpec, TransportError> {
    let config_key = keys.config();
    let t0 = Instant::now();
    let mut forged = 0u64;
    loop {
        // Every reply, not one per key expression: one that does not verify must not hide the
        // launcher's.
        let replies = session
            .get(config_key.clone())
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_millis(500))
            .await
            .map_err(declare_err("query", &config_key))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let bytes = sample.payload().to_bytes();
            match codec::decode::<TrialSpec>(&bytes, None, verify) {
                Ok((_, spec)) => return Ok(spec),
                Err(CodecError::Unauthenticated { .. }) => {
                    forged += 1;
                    tracing::warn!(key = %config_key, "ignored a trial specification that does not verify under the trial key");
                }
                Err(source) => return Err(TransportError::Payload { key: config_key.clone(), source }),
            }
        }
        if t0.elapsed() >= timeout {
            if forged > 0 {
                return Err(TransportError::SpecUnauthenticated { key: config_key, replies: forged });
            }
            return Err(TransportError::NoSpec { key: config_key, waited_s: t0.elapsed().as_secs_f64() });
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

struct NodeState {
    buffer: TickBuffer<TickInputs>,
    rejected: RejectCounts,
    latencies_us: Vec<f64>,
    step_total_s: f64,
    step_max_s: f64,
    ticks_stepped: u64,
    last_tick: u64,
    stopped: bool,
    /// The last tick the launcher recorded (from `status`), for [`ChainNode::FLOW_WINDOW`].
    recorded_through: Option<u64>,
}

impl NodeState {
    fn may_step<N: ChainNode>(&self) -> bool {
        let next = self.buffer.next_tick();
        let credit = match N::FLOW_WINDOW {
            None => true,
            Some(w) => next < w || self.recorded_through.is_some_and(|r| r + w >= next),
        };
        credit
            && !self.stopped
            && self.buffer.peek_next().is_some_and(|s| N::INPUTS.iter().all(|c| s.has(*c)))
    }
}

fn reject(rejected: &mut RejectCounts, key: &str, e: &CodecError) {
    rejected.count(e);
    tracing::warn!(key, error = %e, "rejected payload");
}

/// How long a node waits, after a peer's liveliness token went away, for the status that says the
/// trial finished (the peer then simply exited) before it reports the peer lost.
pub const PEER_LOSS_GRACE: Duration = Duration::from_millis(1000);

/// Runs `node` until the trial finished, its report was fetched and the launcher's token went
/// away (the launcher holds every report then), or `finish_grace` passed after the finish; or
/// until a peer's or the launcher's liveliness token went away mid-trial, or `cancel` fired. Returns the final
/// report.
pub async fn run_node<N: ChainNode>(
    session: &Session,
    keys: &TrialKeys,
    mut node: N,
    cancel: CancellationToken,
    options: &NodeLoopOptions,
) -> Result<NodeReport, TransportError> {
    let auth = node.auth().clone();
    let (tx, mut rx) = mpsc::channel(options.queue_capacity.max(1));
    let mut tasks = JoinSet::new();
    let stop = cancel.child_token();
    let mut listened = N::INPUTS.to_vec();
    listened.push(Channel::Status);
    if N::STARTS_CHAIN {
        listened.push(Channel::Start);
    }
    let mut subscribers = Vec::with_capacity(listened.len());
    for &ch in &listened {
        subscribers.push(subscribe_into(session, &keys.channel(ch), ch, tx.clone()).await?);
    }
    watch_node_tokens(session, keys, &mut tasks, tx.clone(), stop.clone()).await?;
    let stats_key = keys.stats(N::NODE.as_str());
    let q =
        session.declare_queryable(stats_key.clone()).await.map_err(declare_err("queryable", &stats_key))?;
    forward_queries(&mut tasks, q, false, tx.clone(), stop.clone());
    if node.snapshot().is_some() {
        let map_key = keys.map();
        let q =
            session.declare_queryable(map_key.clone()).await.map_err(declare_err("queryable", &map_key))?;
        forward_queries(&mut tasks, q, true, tx.clone(), stop.clone());
    }
    drop(tx);
    let mut publishers = HashMap::new();
    for &ch in N::OUTPUTS {
        let key = keys.channel(ch);
        let p = match ch {
            Channel::Goal | Channel::Cmd | Channel::Decision => monitor_publisher(session, &key).await?,
            _ => publisher(session, &key).await?,
        };
        publishers.insert(ch, p);
    }
    if let Some(count) = options.await_peer_links {
        await_peer_links(session, count).await;
    }
    // Declared last: a peer that sees it knows this node's subscribers are in place.
    let token_key = keys.node_token(N::NODE.as_str());
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(declare_err("liveliness token", &token_key))?;
    tracing::info!(node = N::NODE.as_str(), prefix = keys.prefix(), "node up");

    let mut st = NodeState {
        buffer: TickBuffer::new(options.max_ticks_ahead),
        rejected: RejectCounts::default(),
        latencies_us: Vec::new(),
        step_total_s: 0.0,
        step_max_s: 0.0,
        ticks_stepped: 0,
        last_tick: 0,
        stopped: false,
        recorded_through: None,
    };
    let mut started = false;
    let mut finished_at: Option<Instant> = None;
    let mut report_served = false;
    // The launcher withdraws its token once it holds every node's final report: until then a
    // node that served its report stays, for a reply lost on the way (a session closed right
    // after replying can drop it) is asked for again.
    let mut launcher_gone = false;
    let mut peers = BTreeSet::new();
    // A peer whose token went away before this node saw the trial finish: (name, tick, when).
    // The trial's end races the peers' exits (status and liveliness travel separately), so the
    // loss counts only if no finished status follows within PEER_LOSS_GRACE.
    let mut peer_lost: Option<(Peer, u64, Instant)> = None;
    let far = Duration::from_secs(365 * 24 * 3600);
    let result = loop {
        let deadline = match (finished_at, &peer_lost) {
            (Some(t), _) => t + options.finish_grace,
            (None, Some((_, _, at))) => *at + PEER_LOSS_GRACE,
            (None, None) => Instant::now() + far,
        };
        let incoming = tokio::select! {
            _ = cancel.cancelled() => break Err(TransportError::Interrupted),
            _ = tokio::time::sleep_until(deadline.into()) => match (finished_at, peer_lost.take()) {
                (None, Some((peer, tick, _))) => break Err(TransportError::PeerLost { peer, tick }),
                _ => break Ok(()),
            },
            m = rx.recv() => m,
        };
        let Some(incoming) = incoming else {
            break Err(TransportError::PeerLost { peer: Peer::Session, tick: st.buffer.next_tick() });
        };
        match incoming {
            Incoming::Sample { channel: Channel::Status, bytes } => {
                match auth.decode::<TrialStatus>(&bytes) {
                    Ok((_, s)) if s.state != TrialState::Running => {
                        finished_at.get_or_insert_with(Instant::now);
                        if report_served && launcher_gone {
                            break Ok(());
                        }
                    }
                    Ok((_, s)) => {
                        st.recorded_through = Some(st.recorded_through.map_or(s.tick, |r| r.max(s.tick)));
                        step_ready(&mut node, &mut st, keys, Channel::Status, None, &publishers).await?;
                    }
                    Err(e) => reject(&mut st.rejected, &keys.channel(Channel::Status), &e),
                }
            }
            Incoming::Sample { channel: Channel::Start, bytes } => match auth.decode::<StartSignal>(&bytes) {
                Ok(_) if started => st.rejected.duplicate += 1,
                Ok(_) => {
                    started = true;
                    let out = node.start().map_err(|source| TransportError::Payload {
                        key: keys.channel(Channel::Start),
                        source,
                    })?;
                    publish(&publishers, out).await?;
                }
                Err(e) => reject(&mut st.rejected, &keys.channel(Channel::Start), &e),
            },
            Incoming::Sample { channel, bytes } => {
                accept_input(&mut node, &mut st, keys, channel, &bytes, &auth, &publishers).await?;
            }
            Incoming::Token { key, alive } => {
                let Some(name) = keys.token_node(&key) else { continue };
                if alive {
                    peers.insert(name.to_string());
                    continue;
                }
                if name == "launcher" {
                    launcher_gone = true;
                    if finished_at.is_some() && report_served {
                        break Ok(());
                    }
                }
                // A token that is none of the trial's peers (not a node, not the launcher) ends
                // nothing.
                let peer = Peer::from_token_name(name).filter(|p| *p != Peer::Node(N::NODE));
                if let Some(peer) = peer.filter(|_| finished_at.is_none() && peer_lost.is_none()) {
                    peer_lost = Some((peer, st.buffer.next_tick(), Instant::now()));
                }
            }
            Incoming::Query { map: true, query } => {
                if let Some(snapshot) = node.snapshot() {
                    reply(&query, keys.map(), auth.encode(&snapshot)).await;
                }
            }
            Incoming::Query { map: false, query } => {
                let links = peer_links(session).await;
                reply(&query, stats_key.clone(), auth.encode(&report(&node, &mut st, links))).await;
                // Only the launcher's final query lets the node go; a monitor's does not.
                if query.parameters().contains_key(FINAL_REPORT_PARAMETER) {
                    report_served = true;
                    if finished_at.is_some() && launcher_gone {
                        break Ok(());
                    }
                }
            }
        }
    };
    let links = peer_links(session).await;
    drop(token);
    drop(subscribers);
    stop.cancel();
    shutdown_bounded(tasks).await;
    result.map(|()| report(&node, &mut st, links))
}

/// Replies on `key`, the replier's own key (a query on `…/stats/*` gets one reply per node).
async fn reply(query: &Query, key: String, bytes: Result<Vec<u8>, CodecError>) {
    match bytes {
        Ok(b) => {
            if let Err(e) = query.reply(key, b).await {
                tracing::warn!(key = %query.key_expr(), error = %e, "reply failed");
            }
        }
        Err(e) => tracing::warn!(key = %query.key_expr(), error = %e, "cannot encode reply"),
    }
}

/// The Zenoh peers `session` is linked to directly (its routers not counted).
async fn peer_links(session: &Session) -> u32 {
    u32::try_from(session.info().peers_zid().await.count()).unwrap_or(u32::MAX)
}

fn report<N: ChainNode>(node: &N, st: &mut NodeState, peer_links: u32) -> NodeReport {
    let memory = crate::runtime::ProcessMemory::now().unwrap_or_default();
    let (vm_rss_kib, vm_hwm_kib) = (memory.resident_kib, memory.peak_resident_kib);
    let mut r = NodeReport {
        node: N::NODE.to_string(),
        last_tick: st.last_tick,
        ticks_stepped: st.ticks_stepped,
        step_total_ms: st.step_total_s * 1e3,
        step_max_ms: st.step_max_s * 1e3,
        rejected: st.rejected,
        input_latency: LatencySummary::of(&mut st.latencies_us.clone()),
        vm_rss_kib,
        vm_hwm_kib,
        peer_links,
        ..NodeReport::default()
    };
    node.report(&mut r);
    r
}

async fn publish(
    publishers: &HashMap<Channel, Publisher<'static>>,
    out: StepOutputs,
) -> Result<(), TransportError> {
    for (ch, bytes) in out.messages {
        if let Some(p) = publishers.get(&ch) {
            put(p, bytes).await?;
        }
    }
    Ok(())
}

async fn accept_input<N: ChainNode>(
    node: &mut N,
    st: &mut NodeState,
    keys: &TrialKeys,
    channel: Channel,
    bytes: &[u8],
    auth: &TrialAuth,
    publishers: &HashMap<Channel, Publisher<'static>>,
) -> Result<(), TransportError> {
    // The tag first: nothing that does not verify is filed, or counted as anything but forged.
    let payload = match auth.authenticate(bytes) {
        Ok(p) if p.header.run_id != auth.run_id => {
            let e = CodecError::OtherRun { found: p.header.run_id, expected: auth.run_id };
            reject(&mut st.rejected, &keys.channel(channel), &e);
            return Ok(());
        }
        Ok(p) => p,
        Err(e) => {
            reject(&mut st.rejected, &keys.channel(channel), &e);
            return Ok(());
        }
    };
    let header = payload.header;
    let slot = match st.buffer.slot(header.tick) {
        Ok(slot) => slot,
        Err(SlotRefusal::Stale) | Err(SlotRefusal::TooFarAhead) => {
            st.rejected.stale += 1;
            tracing::warn!(key = %keys.channel(channel), tick = header.tick, "rejected stale payload");
            return Ok(());
        }
    };
    match slot.fill(channel, &payload, auth.run_id) {
        Ok(true) => {}
        Ok(false) => {
            st.rejected.duplicate += 1;
            tracing::warn!(key = %keys.channel(channel), tick = header.tick, "rejected duplicate payload");
            return Ok(());
        }
        Err(e) => {
            reject(&mut st.rejected, &keys.channel(channel), &e);
            return Ok(());
        }
    }
    step_ready(node, st, keys, channel, Some(header.sent_unix_ns), publishers).await
}

/// Steps every complete tick in order. `sent_unix_ns`: the send time of the payload that may have
/// completed the next tick (its latency is recorded).
async fn step_ready<N: ChainNode>(
    node: &mut N,
    st: &mut NodeState,
    keys: &TrialKeys,
    channel: Channel,
    mut sent_unix_ns: Option<u64>,
    publishers: &HashMap<Channel, Publisher<'static>>,
) -> Result<(), TransportError> {
    while st.may_step::<N>() {
        if let Some(sent) = sent_unix_ns.take() {
            st.latencies_us.push(unix_time_ns().saturating_sub(sent) as f64 / 1e3);
        }
        let (tick, inputs) = st.buffer.take_next();
        let t0 = Instant::now();
        let out = node
            .step(inputs)
            .map_err(|source| TransportError::Payload { key: keys.channel(channel), source })?;
        let dt = t0.elapsed().as_secs_f64();
        st.step_total_s += dt;
        st.step_max_s = st.step_max_s.max(dt);
        st.last_tick = tick;
        if out.last {
            st.stopped = true;
        } else {
            st.ticks_stepped += 1;
        }
        publish(publishers, out).await?;
    }
    Ok(())
}
