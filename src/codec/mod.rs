//! The wire format of the Zenoh deployment, in one place: every payload is a fixed 32-byte
//! [`Header`] (magic, schema version, message kind, run id, tick, send time), the message body in
//! bincode 2's standard configuration with little-endian, fixed-size integers
//! ([`bincode_config`]), and a 32-byte tag: HMAC-SHA256 over header and body under the trial's
//! [`TrialKey`] (all zeros in a payload nobody sealed: a recording's). `PROTOCOL.md` documents
//! the byte layout of every message.
//!
//! Pure: no zenoh, no tokio, no I/O. Decoding never panics, and a body's decode is bounded by the
//! body's own size ([`decode_body`]): a string whose length prefix claims more than the body holds
//! fails before it is allocated, and other sequences are preallocated for at most 1 MiB.

mod payloads;
mod trial_key;

pub use payloads::{
    ExplorerTick, LatencySummary, MapSnapshot, NodeReport, RejectCounts, StartSignal, StatusJson, TrialSpec,
};

pub use trial_key::{TRIAL_KEY_ENV, TRIAL_KEY_LEN, TrialKey, TrialKeyError};

use crate::message::{
    Decision, Goal, MapUpdate, Odometry, PoseEstimate, Scan, Tick, TrialStatus, TruePose, VelocityCommand,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// The first four bytes of every payload.
pub const MAGIC: [u8; 4] = *b"EXPL";
/// Bumped whenever the layout of the header or of any body changes.
pub const SCHEMA_VERSION: u16 = 10;
/// Size of [`Header`] on the wire.
pub const HEADER_LEN: usize = 32;
/// Size of the authentication tag that ends every payload.
pub const TAG_LEN: usize = TRIAL_KEY_LEN;
/// The largest body decoded at all (a map snapshot of a 5000 × 5000 grid is 200 MB; every
/// built-in world is far smaller).
pub const BODY_LIMIT_BYTES: usize = 256 << 20;
// `decode_body`'s largest limit bucket is this limit.
const _: () = assert!(BODY_LIMIT_BYTES == 1 << 28);

/// The bincode configuration of every body: little-endian, fixed-size integers (u32 is 4 bytes,
/// u64 and lengths 8), so that the layout is easy to decode by hand.
pub fn bincode_config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::NoLimit,
> {
    bincode::config::standard().with_little_endian().with_fixed_int_encoding()
}

/// Decodes a body in [`bincode_config`] and returns the message and the bytes it used, never
/// reading or allocating for more than the body holds. bincode counts every byte a decode reads
/// against a limit, including the whole length of a string or byte buffer before it allocates
/// one, and with fixed-size integers a valid body reads exactly its own bytes; so the limit is
/// the body's length rounded up to a power of two (bincode's limit is a constant of the type),
/// and a length prefix that claims more fails without allocating. Sequences of other elements
/// are preallocated by serde for at most 1 MiB and grow only as elements are actually read.
pub fn decode_body<T: DeserializeOwned>(body: &[u8]) -> Result<(T, usize), bincode::error::DecodeError> {
    if body.len() > BODY_LIMIT_BYTES {
        return Err(bincode::error::DecodeError::LimitExceeded);
    }
    macro_rules! with_limit {
        ($($bits:literal),*) => {
            $(if body.len() <= 1usize << $bits {
                let config = bincode_config().with_limit::<{ 1usize << $bits }>();
                return bincode::serde::decode_from_slice(body, config);
            })*
        };
    }
    // The last bucket is BODY_LIMIT_BYTES itself (2^28).
    with_limit!(6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28);
    Err(bincode::error::DecodeError::LimitExceeded)
}

/// What a payload holds; the `u16` in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u16)]
pub enum MessageKind {
    TruePose = 1,
    Odometry = 2,
    Scan = 3,
    PoseEstimate = 4,
    MapUpdate = 5,
    ExplorerTick = 6,
    Goal = 7,
    VelocityCommand = 8,
    TrialStatus = 9,
    TrialSpec = 10,
    StartSignal = 11,
    NodeReport = 12,
    MapSnapshot = 13,
    Decision = 14,
    // The experiment's messages between its supervisor and remote workers
    // (`crate::experiment_remote::wire`): unsealed, run id, tick and send time 0.
    ExperimentOffer = 15,
    LeaseRequest = 16,
    LeaseReply = 17,
    ResultReport = 18,
    ResultReply = 19,
}

impl MessageKind {
    pub const ALL: [MessageKind; 19] = [
        MessageKind::TruePose,
        MessageKind::Odometry,
        MessageKind::Scan,
        MessageKind::PoseEstimate,
        MessageKind::MapUpdate,
        MessageKind::ExplorerTick,
        MessageKind::Goal,
        MessageKind::VelocityCommand,
        MessageKind::TrialStatus,
        MessageKind::TrialSpec,
        MessageKind::StartSignal,
        MessageKind::NodeReport,
        MessageKind::MapSnapshot,
        MessageKind::Decision,
        MessageKind::ExperimentOffer,
        MessageKind::LeaseRequest,
        MessageKind::LeaseReply,
        MessageKind::ResultReport,
        MessageKind::ResultReply,
    ];

    pub fn from_u16(v: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u16 == v)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            MessageKind::TruePose => "TruePose",
            MessageKind::Odometry => "Odometry",
            MessageKind::Scan => "Scan",
            MessageKind::PoseEstimate => "PoseEstimate",
            MessageKind::MapUpdate => "MapUpdate",
            MessageKind::ExplorerTick => "ExplorerTick",
            MessageKind::Goal => "Goal",
            MessageKind::VelocityCommand => "VelocityCommand",
            MessageKind::TrialStatus => "TrialStatus",
            MessageKind::TrialSpec => "TrialSpec",
            MessageKind::StartSignal => "StartSignal",
            MessageKind::NodeReport => "NodeReport",
            MessageKind::MapSnapshot => "MapSnapshot",
            MessageKind::Decision => "Decision",
            MessageKind::ExperimentOffer => "ExperimentOffer",
            MessageKind::LeaseRequest => "LeaseRequest",
            MessageKind::LeaseReply => "LeaseReply",
            MessageKind::ResultReport => "ResultReport",
            MessageKind::ResultReply => "ResultReply",
        }
    }
}

/// The fixed header in front of every body (all integers little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub schema_version: u16,
    pub kind: MessageKind,
    /// Random id of one run of a trial, from its [`TrialSpec`]: tells this run's messages from
    /// those of an earlier run under the same key.
    pub run_id: u64,
    /// The tick the body belongs to (equal to the body's own `tick` field where it has one).
    pub tick: Tick,
    /// Sender's wall clock when it encoded the payload, nanoseconds since the Unix epoch (for
    /// latency figures only; never read by a node's step).
    pub sent_unix_ns: u64,
}

impl Header {
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[0..4].copy_from_slice(&MAGIC);
        b[4..6].copy_from_slice(&self.schema_version.to_le_bytes());
        b[6..8].copy_from_slice(&(self.kind as u16).to_le_bytes());
        b[8..16].copy_from_slice(&self.run_id.to_le_bytes());
        b[16..24].copy_from_slice(&self.tick.to_le_bytes());
        b[24..32].copy_from_slice(&self.sent_unix_ns.to_le_bytes());
        b
    }

    /// Parses and checks the magic, the schema version and the kind.
    pub fn parse(bytes: &[u8]) -> Result<Self, CodecError> {
        if bytes.len() < HEADER_LEN {
            return Err(CodecError::Truncated { len: bytes.len() });
        }
        if bytes[0..4] != MAGIC {
            return Err(CodecError::BadMagic);
        }
        let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let u64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&bytes[i..i + 8]);
            u64::from_le_bytes(a)
        };
        let schema_version = u16_at(4);
        if schema_version != SCHEMA_VERSION {
            return Err(CodecError::WrongVersion { found: schema_version, expected: SCHEMA_VERSION });
        }
        let kind_raw = u16_at(6);
        let kind = MessageKind::from_u16(kind_raw).ok_or(CodecError::UnknownKind { kind: kind_raw })?;
        Ok(Self { schema_version, kind, run_id: u64_at(8), tick: u64_at(16), sent_unix_ns: u64_at(24) })
    }
}

/// Why a payload was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    #[error(
        "truncated payload: {len} bytes, shorter than the {HEADER_LEN}-byte header and {TAG_LEN}-byte tag"
    )]
    Truncated { len: usize },
    #[error(
        "{kind} payload whose tag does not verify under this trial's key (forged, altered or of another trial)"
    )]
    Unauthenticated { kind: &'static str },
    #[error("not an explore payload (bad magic)")]
    BadMagic,
    #[error("schema version {found}, this build speaks {expected}")]
    WrongVersion { found: u16, expected: u16 },
    #[error("unknown message kind {kind}")]
    UnknownKind { kind: u16 },
    #[error("expected a {expected} payload, got {found}")]
    WrongKind { expected: &'static str, found: &'static str },
    #[error("payload of run {found:#018x}, this trial's run is {expected:#018x}")]
    OtherRun { found: u64, expected: u64 },
    #[error("malformed {kind} body: {message}")]
    Body { kind: &'static str, message: String },
    #[error("{kind} body has {extra} trailing bytes")]
    TrailingBytes { kind: &'static str, extra: usize },
    #[error("header tick {header} differs from the body's tick {body}")]
    TickMismatch { header: Tick, body: Tick },
    #[error("cannot encode {kind}: {message}")]
    Encode { kind: &'static str, message: String },
}

impl CodecError {
    /// Whether the payload came from another run of the trial (as opposed to being malformed).
    pub fn is_other_run(&self) -> bool {
        matches!(self, CodecError::OtherRun { .. })
    }
}

/// A message body that travels with a [`Header`].
pub trait WireMessage: Serialize + DeserializeOwned {
    const KIND: MessageKind;
    /// The tick written into the header.
    fn wire_tick(&self) -> Tick;
}

macro_rules! wire_message {
    ($t:ty, $kind:ident, |$m:ident| $tick:expr) => {
        impl WireMessage for $t {
            const KIND: MessageKind = MessageKind::$kind;
            fn wire_tick(&self) -> Tick {
                let $m = self;
                $tick
            }
        }
    };
}

wire_message!(TruePose, TruePose, |m| m.tick);
wire_message!(Odometry, Odometry, |m| m.tick);
wire_message!(Scan, Scan, |m| m.tick);
wire_message!(PoseEstimate, PoseEstimate, |m| m.tick);
wire_message!(MapUpdate, MapUpdate, |m| m.tick);
wire_message!(ExplorerTick, ExplorerTick, |m| m.status.tick);
wire_message!(Goal, Goal, |m| m.tick);
wire_message!(VelocityCommand, VelocityCommand, |m| m.tick);
wire_message!(TrialStatus, TrialStatus, |m| m.tick);
wire_message!(TrialSpec, TrialSpec, |_m| 0);
wire_message!(StartSignal, StartSignal, |_m| 0);
wire_message!(NodeReport, NodeReport, |m| m.last_tick);
wire_message!(MapSnapshot, MapSnapshot, |m| m.tick);
wire_message!(Decision, Decision, |m| m.tick);

/// Wall clock in nanoseconds since the Unix epoch (0 if the clock is before it).
pub fn unix_time_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}

/// Header, body and tag under `key`, stamped with the current wall clock.
pub fn encode<M: WireMessage>(message: &M, run_id: u64, key: &TrialKey) -> Result<Vec<u8>, CodecError> {
    let header = Header {
        schema_version: SCHEMA_VERSION,
        kind: M::KIND,
        run_id,
        tick: message.wire_tick(),
        sent_unix_ns: unix_time_ns(),
    };
    encode_with_header(message, header, Seal::Key(key))
}

/// Who seals a payload.
#[derive(Debug, Clone, Copy)]
pub enum Seal<'a> {
    /// The tag is HMAC-SHA256 under this key.
    Key(&'a TrialKey),
    /// The tag is all zeros: a payload stored in a file (a recording), not sent to nodes.
    Unsealed,
}

/// Header (as given, except the kind, which is `M`'s), body and tag.
pub fn encode_with_header<M: WireMessage>(
    message: &M,
    header: Header,
    seal: Seal<'_>,
) -> Result<Vec<u8>, CodecError> {
    let header = Header { kind: M::KIND, ..header };
    let mut out = Vec::with_capacity(HEADER_LEN + 64);
    out.extend_from_slice(&header.to_bytes());
    bincode::serde::encode_into_std_write(message, &mut out, bincode_config())
        .map_err(|e| CodecError::Encode { kind: M::KIND.as_str(), message: e.to_string() })?;
    let tag = match seal {
        Seal::Key(key) => key.tag(&[&out]),
        Seal::Unsealed => [0; TAG_LEN],
    };
    out.extend_from_slice(&tag);
    Ok(out)
}

/// How a receiver treats the tag.
#[derive(Debug, Clone, Copy)]
pub enum Verify<'a> {
    /// Reject a payload whose tag is not HMAC-SHA256 of its header and body under this key.
    Key(&'a TrialKey),
    /// Do not check it: a monitor that was not given the trial's key, or a recording read back.
    Unchecked,
}

/// A payload whose header parsed and whose tag passed [`Verify`]; its body is not decoded yet.
#[derive(Debug, Clone, Copy)]
pub struct Authenticated<'a> {
    pub header: Header,
    body: &'a [u8],
}

/// Parses the header (magic, schema version, kind) and checks the tag as `verify` says, before
/// anything of the body is read.
pub fn authenticate<'a>(bytes: &'a [u8], verify: Verify<'_>) -> Result<Authenticated<'a>, CodecError> {
    let header = Header::parse(bytes)?;
    if bytes.len() < HEADER_LEN + TAG_LEN {
        return Err(CodecError::Truncated { len: bytes.len() });
    }
    let (signed, tag) = bytes.split_at(bytes.len() - TAG_LEN);
    if let Verify::Key(key) = verify
        && !key.verifies(&[signed], tag)
    {
        return Err(CodecError::Unauthenticated { kind: header.kind.as_str() });
    }
    Ok(Authenticated { header, body: &signed[HEADER_LEN..] })
}

/// Decodes a payload of kind `M`, checking its tag as `verify` says; `run_id`, if given, must
/// match the header's.
pub fn decode<M: WireMessage>(
    bytes: &[u8],
    run_id: Option<u64>,
    verify: Verify<'_>,
) -> Result<(Header, M), CodecError> {
    decode_authenticated(&authenticate(bytes, verify)?, run_id)
}

/// Decodes the body of an authenticated payload as `M`; `run_id`, if given, must match the
/// header's.
pub fn decode_authenticated<M: WireMessage>(
    payload: &Authenticated<'_>,
    run_id: Option<u64>,
) -> Result<(Header, M), CodecError> {
    let header = payload.header;
    if header.kind != M::KIND {
        return Err(CodecError::WrongKind { expected: M::KIND.as_str(), found: header.kind.as_str() });
    }
    if let Some(expected) = run_id.filter(|r| *r != header.run_id) {
        return Err(CodecError::OtherRun { found: header.run_id, expected });
    }
    let body = payload.body;
    let kind = M::KIND.as_str();
    let (message, used): (M, usize) =
        decode_body(body).map_err(|e| CodecError::Body { kind, message: e.to_string() })?;
    if used != body.len() {
        return Err(CodecError::TrailingBytes { kind, extra: body.len() - used });
    }
    let body_tick = message.wire_tick();
    if body_tick != header.tick && M::KIND != MessageKind::TrialSpec && M::KIND != MessageKind::StartSignal {
        return Err(CodecError::TickMismatch { header: header.tick, body: body_tick });
    }
    Ok((header, message))
}

/// A trial run's sender and receiver side of the wire: its run id and its key. What a node and
/// the launcher seal their payloads with and check others' against.
#[derive(Debug, Clone)]
pub struct TrialAuth {
    pub run_id: u64,
    key: TrialKey,
}

impl TrialAuth {
    pub fn new(run_id: u64, key: TrialKey) -> Self {
        Self { run_id, key }
    }

    pub fn key(&self) -> &TrialKey {
        &self.key
    }

    /// [`encode`] with this run and key.
    pub fn encode<M: WireMessage>(&self, message: &M) -> Result<Vec<u8>, CodecError> {
        encode(message, self.run_id, &self.key)
    }

    /// [`decode`] checked against this key and run.
    pub fn decode<M: WireMessage>(&self, bytes: &[u8]) -> Result<(Header, M), CodecError> {
        decode(bytes, Some(self.run_id), Verify::Key(&self.key))
    }

    /// [`authenticate`] against this key (the run is not checked).
    pub fn authenticate<'a>(&self, bytes: &'a [u8]) -> Result<Authenticated<'a>, CodecError> {
        authenticate(bytes, Verify::Key(&self.key))
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_properties;
