//! [`FoxgloveLive`]: the view of an in-process trial served live to Foxglove, over its WebSocket
//! protocol (the official SDK's server), as the trial runs.

use super::foxglove_json::schema;
use super::foxglove_view::{FoxgloveView, ViewTopic};
use crate::runtime::{TickMessages, TickObserver};
use crate::trial_keys::{InvalidKeySegment, TrialKeys};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelId, Context, FoxgloveError, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Where `explore run --foxglove` serves without an address: Foxglove's own default.
pub const DEFAULT_FOXGLOVE_ADDRESS: &str = "127.0.0.1:8765";
/// How long [`FoxgloveLive::finish`] waits for the server's tasks to end.
const STOP_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the server stays up after the last tick while a client is connected, so that the
/// queued last tick (its final map) reaches it before the connection closes.
const LINGER: Duration = Duration::from_millis(250);

/// Why the live view could not start; once started it never fails the trial.
#[derive(Debug, thiserror::Error)]
pub enum LiveViewError {
    #[error("{address}: not a HOST:PORT address ({reason})")]
    Address { address: String, reason: String },
    #[error("{address}: {source}")]
    Serve { address: String, source: FoxgloveError },
    #[error("starting the server's runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Keys(#[from] InvalidKeySegment),
    #[error("{topic}: {source}")]
    Channel { topic: String, source: FoxgloveError },
}

/// What a live view served, once stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveSummary {
    /// The address it listened on (the port the system chose, for port 0).
    pub address: SocketAddr,
    /// Messages handed to the server for at least one subscribed client.
    pub messages: u64,
    /// Messages that could not be encoded (none is expected); the trial went on regardless.
    pub encode_errors: u64,
    /// Clients still connected at the end.
    pub clients_at_end: usize,
}

/// Serves the view of one in-process trial ([`FoxgloveView`]: the topics of a recording, JSON
/// with JSON Schemas, stamped with sim time) on a WebSocket in Foxglove's protocol. JSON rather
/// than the SDK's protobuf schema types so that recordings, built without this feature, and the
/// live view share one converter and carry the same bytes.
///
/// A client never slows or changes the trial: a topic nobody subscribed to is not even encoded,
/// and a subscribed one is handed to the SDK, which only queues it. Its server keeps a bounded
/// queue per client (1024 messages by default) that drops the oldest message when full, and
/// disconnects a client whose control queue fills; the sockets are written by its own tasks on a
/// runtime of ours (one worker thread), so the trial's thread never waits on the network.
pub struct FoxgloveLive {
    view: FoxgloveView,
    channels: Vec<(ViewTopic, Arc<RawChannel>)>,
    /// Set when a client subscribes to the map: it gets the map at the next tick, not the next
    /// period's.
    map_wanted: Arc<AtomicBool>,
    address: SocketAddr,
    messages: u64,
    encode_errors: u64,
    server: Option<foxglove::WebSocketServerHandle>,
    runtime: Option<tokio::runtime::Runtime>,
    /// The channels' context, which the server sees by a weak reference only.
    _context: Arc<Context>,
}

/// Sees subscriptions to the map channel.
struct MapSubscriptions {
    map: ChannelId,
    wanted: Arc<AtomicBool>,
}

impl ServerListener for MapSubscriptions {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.id() == self.map {
            self.wanted.store(true, Ordering::Relaxed);
        }
    }
}

/// `address` as one socket address: `HOST:PORT`, a name resolved to its first address.
fn resolve(address: &str) -> Result<SocketAddr, LiveViewError> {
    let bad = |reason: String| LiveViewError::Address { address: address.to_string(), reason };
    let mut found = address.to_socket_addrs().map_err(|e| bad(e.to_string()))?;
    found.next().ok_or_else(|| bad("it names no address".into()))
}

impl FoxgloveLive {
    /// Starts serving the trial `trial` (robot `robot`, ticks `dt_s` apart) at `address`
    /// (`HOST:PORT`; port 0 lets the system choose, see [`Self::address`]).
    pub fn start(address: &str, trial: &str, robot: &str, dt_s: f64) -> Result<Self, LiveViewError> {
        let requested = resolve(address)?;
        let keys = TrialKeys::new(trial, robot)?;
        let view = FoxgloveView::new(&keys, dt_s);
        let context = Context::new();
        let mut channels = Vec::new();
        for topic in ViewTopic::ALL {
            let name = view.topic(topic);
            let text = schema(topic.schema_name()).map(|s| s.to_string()).unwrap_or_default();
            let channel = context
                .channel_builder(name.clone())
                .message_encoding("json")
                .schema(Schema::new(topic.schema_name(), "jsonschema", text.into_bytes()))
                .build_raw()
                .map_err(|source| LiveViewError::Channel { topic: name, source })?;
            channels.push((topic, channel));
        }
        let map_wanted = Arc::new(AtomicBool::new(false));
        let map = channels.iter().find(|(t, _)| *t == ViewTopic::Map).map(|(_, c)| c.id());
        let listener = map.map(|map| Arc::new(MapSubscriptions { map, wanted: map_wanted.clone() }));
        // Multi-threaded (one worker): the SDK's tasks run there while this thread runs the
        // trial. Our own runtime, not the SDK's global one, so that `finish` ends its threads.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("explore-foxglove")
            .enable_all()
            .build()
            .map_err(LiveViewError::Runtime)?;
        // The SDK binds `format!("{host}:{port}")`: an IPv6 host needs its brackets.
        let host = match requested {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let mut server =
            WebSocketServer::new().context(&context).name("explore").bind(host, requested.port());
        if let Some(listener) = listener {
            server = server.listener(listener);
        }
        // Started inside our runtime, so the server spawns its tasks there.
        let handle = runtime
            .block_on(server.start())
            .map_err(|source| LiveViewError::Serve { address: address.to_string(), source })?;
        let address = SocketAddr::new(requested.ip(), handle.port());
        Ok(Self {
            view,
            channels,
            map_wanted,
            address,
            messages: 0,
            encode_errors: 0,
            server: Some(handle),
            runtime: Some(runtime),
            _context: context,
        })
    }

    /// The address the server listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Whether a client is subscribed to `topic` now.
    pub fn watched(&self, topic: ViewTopic) -> bool {
        self.channels.iter().any(|(t, c)| *t == topic && c.has_sinks())
    }

    /// `ws://ADDRESS`, what a Foxglove client opens.
    pub fn url(&self) -> String {
        format!("ws://{}", self.address)
    }

    /// Stops the server (after a short linger while a client is connected, so the last tick
    /// reaches it), waits a bounded time for its tasks and ends its runtime.
    pub fn finish(mut self) -> LiveSummary {
        let clients_at_end = self.server.as_ref().map_or(0, |s| s.client_count());
        self.stop();
        LiveSummary {
            address: self.address,
            messages: self.messages,
            encode_errors: self.encode_errors,
            clients_at_end,
        }
    }

    fn stop(&mut self) {
        let Some(server) = self.server.take() else { return };
        let Some(runtime) = self.runtime.take() else { return };
        if server.client_count() > 0 {
            std::thread::sleep(LINGER);
        }
        let shutdown = server.stop();
        let _ = runtime.block_on(async { tokio::time::timeout(STOP_TIMEOUT, shutdown.wait()).await });
        runtime.shutdown_timeout(STOP_TIMEOUT);
    }
}

impl Drop for FoxgloveLive {
    fn drop(&mut self) {
        self.stop();
    }
}

impl TickObserver for FoxgloveLive {
    fn on_tick(&mut self, t: &TickMessages<'_>) {
        let meta = PartialMetadata::with_log_time(self.view.time_ns(t.true_pose.tick));
        for (topic, channel) in &self.channels {
            // No subscriber, no work: the trial runs as without the view.
            if !channel.has_sinks() {
                continue;
            }
            let message = if *topic == ViewTopic::Map && self.map_wanted.swap(false, Ordering::Relaxed) {
                self.view.message_now(*topic, t)
            } else {
                self.view.message(*topic, t)
            };
            match message {
                Ok(Some(bytes)) => {
                    // Never blocks: the SDK queues it per client, dropping the oldest when full.
                    channel.log_with_meta(&bytes, meta);
                    self.messages += 1;
                }
                Ok(None) => {}
                Err(_) => self.encode_errors += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_resolve_or_say_why_not() {
        assert_eq!(resolve("127.0.0.1:8765").expect("v4").port(), 8765);
        assert!(resolve("[::1]:0").expect("v6").is_ipv6());
        for bad in ["127.0.0.1", "127.0.0.1:99999", "no port", ""] {
            match resolve(bad) {
                Err(e @ LiveViewError::Address { .. }) => assert!(e.to_string().contains(bad), "{e}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_server_on_port_0_says_its_port_and_a_taken_port_is_an_error() {
        let live = FoxgloveLive::start("127.0.0.1:0", "t", "robot1", 0.1).expect("serves");
        let address = live.address();
        assert!(address.port() != 0 && live.url() == format!("ws://{address}"));
        match FoxgloveLive::start(&address.to_string(), "t", "robot1", 0.1) {
            Err(e @ LiveViewError::Serve { .. }) => {
                assert!(e.to_string().contains(&address.to_string()), "{e}")
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("two servers on {address}"),
        }
        let summary = live.finish();
        assert_eq!((summary.messages, summary.clients_at_end), (0, 0));
        assert!(std::net::TcpListener::bind(address).is_ok(), "the port is free again once finished");
    }
}
