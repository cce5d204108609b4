//! A minimal Foxglove WebSocket client, blocking and bounded in time: what the live view's tests
//! and `examples/foxglove_client.rs` use to talk to `explore run --foxglove`. It speaks the
//! `foxglove.sdk.v1` subprotocol (the SDK's name for the protocol once called
//! `foxglove.websocket.v1`; the two are the same): JSON `serverInfo` and `advertise` from the
//! server, JSON `subscribe` from the client, and binary `messageData` frames (opcode 0x01, the
//! subscription id as u32 LE, the log time as u64 LE, the payload).
#![allow(dead_code, reason = "the tests and the example use different parts")]

use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::handshake::HandshakeError;
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// The subprotocol the client offers.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// Each socket read waits at most this long, so that every wait stays within its deadline.
const READ_SLICE: Duration = Duration::from_millis(100);
/// A refused subscription is sent again after this long ...
const RESUBSCRIBE_AFTER: Duration = Duration::from_millis(20);
/// ... at most this many times.
const RESUBSCRIBE_MAX: u32 = 50;

/// One advertised channel.
#[derive(Debug, Clone)]
pub struct Advertised {
    pub id: u64,
    pub schema_name: String,
    pub encoding: String,
}

/// One `messageData` frame.
#[derive(Debug, Clone)]
pub struct MessageData {
    pub subscription: u32,
    pub log_time_ns: u64,
    pub payload: Vec<u8>,
}

/// What the server said other than message data, and whether it closed.
#[derive(Debug)]
pub enum Event {
    Data(MessageData),
    Json(serde_json::Value),
    Closed,
}

pub struct FoxgloveClient {
    socket: WebSocket<TcpStream>,
    /// The server's `serverInfo`.
    pub server_info: serde_json::Value,
    /// Advertised channels by topic (an `unadvertise` removes them).
    pub channels: BTreeMap<String, Advertised>,
    /// Topics unadvertised so far.
    pub unadvertised: Vec<String>,
    /// The topics of [`Self::subscribe_new`]'s subscriptions, by subscription id (the channel id).
    pub subscribed: BTreeMap<u32, String>,
    /// Every subscription sent, by channel id.
    sent: BTreeMap<u64, Sent>,
}

/// One subscription sent: its id, how often the server refused it, and when to send it again.
#[derive(Debug, Clone, Copy)]
struct Sent {
    id: u64,
    refusals: u32,
    again_at: Option<Instant>,
}

impl Sent {
    fn new(id: u64) -> Self {
        Self { id, refusals: 0, again_at: None }
    }
}

fn timed_out(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut))
}

impl FoxgloveClient {
    /// Connects to `address` and reads the server's `serverInfo`, all before `deadline`.
    pub fn connect(address: SocketAddr, deadline: Instant) -> Result<Self, String> {
        let left = || deadline.saturating_duration_since(Instant::now()).max(Duration::from_millis(1));
        let stream =
            TcpStream::connect_timeout(&address, left()).map_err(|e| format!("connect {address}: {e}"))?;
        stream.set_read_timeout(Some(READ_SLICE)).map_err(|e| e.to_string())?;
        stream.set_write_timeout(Some(left())).map_err(|e| e.to_string())?;
        let mut request = format!("ws://{address}").into_client_request().map_err(|e| e.to_string())?;
        request.headers_mut().insert("Sec-WebSocket-Protocol", SUBPROTOCOL.parse().map_err(|_| "header")?);
        // A whole map grid is one message, a few MB as JSON.
        let config =
            WebSocketConfig::default().max_message_size(Some(256 << 20)).max_frame_size(Some(256 << 20));
        let mut handshake = tungstenite::client::client_with_config(request, stream, Some(config));
        let (socket, response) = loop {
            match handshake {
                Ok(done) => break done,
                Err(HandshakeError::Interrupted(mid)) if Instant::now() < deadline => {
                    handshake = mid.handshake()
                }
                Err(e) => return Err(format!("handshake with {address}: {e}")),
            }
        };
        let protocol = response.headers().get("sec-websocket-protocol").and_then(|v| v.to_str().ok());
        if protocol != Some(SUBPROTOCOL) {
            return Err(format!("the server chose subprotocol {protocol:?}"));
        }
        let mut client = Self {
            socket,
            server_info: serde_json::Value::Null,
            channels: BTreeMap::new(),
            unadvertised: Vec::new(),
            subscribed: BTreeMap::new(),
            sent: BTreeMap::new(),
        };
        loop {
            match client.next(deadline)? {
                Some(Event::Json(v)) if v["op"] == "serverInfo" => {
                    client.server_info = v;
                    return Ok(client);
                }
                Some(Event::Json(v)) => client.note(&v),
                Some(Event::Data(_)) => return Err("message data before serverInfo".into()),
                Some(Event::Closed) => return Err("closed before serverInfo".into()),
                None => return Err("no serverInfo in time".into()),
            }
        }
    }

    /// Keeps the channels of an `advertise` message, forgets those of an `unadvertise`.
    fn note(&mut self, v: &serde_json::Value) {
        // The Foxglove SDK (0.30.3, `ConnectedClient::advertise_channels`) sends a channel's
        // advertisement before it records the channel as advertised to this client, so a
        // subscription sent at once can be refused as "Unknown channel ID: N" (seen in CI under
        // load, twice in a row for one channel): it is sent again [`RESUBSCRIBE_AFTER`] later, up
        // to [`RESUBSCRIBE_MAX`] times.
        if v["op"] == "status" {
            let message = v["message"].as_str().unwrap_or_default();
            let refused =
                message.strip_prefix("Unknown channel ID: ").and_then(|n| n.trim().parse::<u64>().ok());
            let advertised = |c: u64| self.channels.values().any(|a| a.id == c);
            if let Some(channel) = refused.filter(|c| advertised(*c))
                && let Some(sent) = self.sent.get_mut(&channel).filter(|s| s.refusals < RESUBSCRIBE_MAX)
            {
                sent.refusals += 1;
                sent.again_at = Some(Instant::now() + RESUBSCRIBE_AFTER);
            }
            return;
        }
        if v["op"] == "unadvertise" {
            for id in v["channelIds"].as_array().into_iter().flatten().filter_map(|i| i.as_u64()) {
                let gone: Vec<String> =
                    self.channels.iter().filter(|(_, c)| c.id == id).map(|(t, _)| t.clone()).collect();
                for topic in gone {
                    self.channels.remove(&topic);
                    self.unadvertised.push(topic);
                }
            }
            return;
        }
        if v["op"] != "advertise" {
            return;
        }
        for c in v["channels"].as_array().into_iter().flatten() {
            let (Some(topic), Some(id)) = (c["topic"].as_str(), c["id"].as_u64()) else { continue };
            let text = |k: &str| c[k].as_str().unwrap_or_default().to_string();
            self.channels.insert(
                topic.into(),
                Advertised { id, schema_name: text("schemaName"), encoding: text("encoding") },
            );
        }
    }

    /// Sends again the refused subscriptions whose time has come.
    fn resubscribe_due(&mut self) -> Result<(), String> {
        let now = Instant::now();
        for (channel, sent) in self.sent.iter_mut().filter(|(_, s)| s.again_at.is_some_and(|t| t <= now)) {
            sent.again_at = None;
            let again = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": sent.id, "channelId": channel}]});
            self.socket.send(Message::text(again.to_string())).map_err(|e| format!("subscribe: {e}"))?;
        }
        Ok(())
    }

    /// The server's next message, or none if `deadline` passes first.
    pub fn next(&mut self, deadline: Instant) -> Result<Option<Event>, String> {
        while Instant::now() < deadline {
            self.resubscribe_due()?;
            let message = match self.socket.read() {
                Ok(m) => m,
                Err(e) if timed_out(&e) => continue,
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    return Ok(Some(Event::Closed));
                }
                Err(tungstenite::Error::Protocol(p)) if p.to_string().contains("reset without closing") => {
                    return Ok(Some(Event::Closed));
                }
                Err(e) => return Err(format!("read: {e}")),
            };
            return match message {
                Message::Text(text) => {
                    let v: serde_json::Value =
                        serde_json::from_str(&text).map_err(|e| format!("{e}: {text}"))?;
                    self.note(&v);
                    Ok(Some(Event::Json(v)))
                }
                Message::Binary(bytes) => {
                    if bytes.len() < 13 || bytes[0] != 0x01 {
                        return Err(format!("not a messageData frame: {:?}", &bytes[..bytes.len().min(13)]));
                    }
                    let subscription = u32::from_le_bytes(bytes[1..5].try_into().expect("4 bytes"));
                    let log_time_ns = u64::from_le_bytes(bytes[5..13].try_into().expect("8 bytes"));
                    Ok(Some(Event::Data(MessageData {
                        subscription,
                        log_time_ns,
                        payload: bytes[13..].to_vec(),
                    })))
                }
                Message::Close(_) => Ok(Some(Event::Closed)),
                _ => continue,
            };
        }
        Ok(None)
    }

    /// Waits until every topic of `topics` is advertised.
    pub fn wait_for(&mut self, topics: &[&str], deadline: Instant) -> Result<(), String> {
        while !topics.iter().all(|t| self.channels.contains_key(*t)) {
            match self.next(deadline)? {
                Some(Event::Json(_)) => {}
                Some(Event::Closed) => return Err("closed before advertising".into()),
                Some(Event::Data(_)) => return Err("message data before subscribing".into()),
                None => {
                    return Err(format!(
                        "not advertised in time: {topics:?}; got {:?}",
                        self.channels.keys()
                    ));
                }
            }
        }
        Ok(())
    }

    /// Subscribes to `topics` (advertised ones), the subscription of `topics[i]` numbered `i`.
    pub fn subscribe(&mut self, topics: &[&str]) -> Result<(), String> {
        let subscriptions: Vec<serde_json::Value> = topics
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let id =
                    self.channels.get(*t).map(|c| c.id).ok_or_else(|| format!("{t} is not advertised"))?;
                Ok(serde_json::json!({"id": i, "channelId": id}))
            })
            .collect::<Result<_, String>>()?;
        for s in &subscriptions {
            let (channel, id) =
                (s["channelId"].as_u64().unwrap_or_default(), s["id"].as_u64().unwrap_or_default());
            self.sent.insert(channel, Sent::new(id));
        }
        let text = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions}).to_string();
        self.socket.send(Message::text(text)).map_err(|e| format!("subscribe: {e}"))
    }

    /// Subscribes to every advertised channel not subscribed to by this method yet, each with its
    /// channel id as the subscription id ([`Self::subscribed`]); returns how many.
    pub fn subscribe_new(&mut self) -> Result<usize, String> {
        let new: Vec<(u32, String)> = self
            .channels
            .iter()
            .map(|(t, c)| (c.id as u32, t.clone()))
            .filter(|(id, _)| !self.subscribed.contains_key(id))
            .collect();
        if new.is_empty() {
            return Ok(0);
        }
        let subscriptions: Vec<serde_json::Value> =
            new.iter().map(|(id, _)| serde_json::json!({"id": id, "channelId": id})).collect();
        let text = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions}).to_string();
        self.socket.send(Message::text(text)).map_err(|e| format!("subscribe: {e}"))?;
        let n = new.len();
        self.sent.extend(new.iter().map(|(id, _)| (u64::from(*id), Sent::new(u64::from(*id)))));
        self.subscribed.extend(new);
        Ok(n)
    }
}
