//! The messages between the supervisor and its remote workers, and their framing: magic `EXPW`,
//! `u16` version, `u16` kind (little-endian), then the body in bincode 2 through serde.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The first four bytes of every message.
pub const WIRE_MAGIC: [u8; 4] = *b"EXPW";
/// Bumped whenever a message's layout changes.
pub const WIRE_VERSION: u16 = 1;
const HEADER_LEN: usize = 8;

/// A message with its kind (the `u16` after the version).
pub trait WireMessage: Serialize + DeserializeOwned {
    const KIND: u16;
    const NAME: &'static str;
}

/// What the supervisor serves on `…/info`: enough for a worker to run any trial of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentOffer {
    pub name: String,
    /// SHA-256 (hex) of `file_bytes`.
    pub sha256: String,
    /// The experiment file's bytes, exactly (so that the worker's copy has the same hash).
    pub file_bytes: Vec<u8>,
    pub trials: u64,
    pub time_limit_s: f64,
}

/// A worker asking for one trial (one request per free slot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseRequest {
    pub worker: String,
}

/// A trial handed to a worker for one attempt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaseGrant {
    pub lease_id: u64,
    pub index: u64,
    /// The trial's key (a check that both sides resolved the same experiment).
    pub key: String,
    pub attempt: u32,
    pub time_limit_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LeaseReply {
    Granted(LeaseGrant),
    /// Nothing to hand out now; ask again after `retry_after_ms`.
    Wait {
        retry_after_ms: u64,
    },
    /// Every trial has a result: the worker may leave.
    Done,
    Refused {
        reason: String,
    },
}

/// One output file of a trial (`summary.json`, `trajectory.csv`, `map.png`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialFile {
    pub name: String,
    pub bytes: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ReportedOutcome {
    /// The trial's `result.json` (a [`crate::experiment::TrialResultLine`] as JSON).
    Finished {
        result_json: String,
    },
    Failed {
        reason: String,
    },
}

/// How a worker's attempt ended, for lease `lease_id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultReport {
    pub lease_id: u64,
    pub worker: String,
    pub index: u64,
    pub attempt: u32,
    pub outcome: ReportedOutcome,
    pub files: Vec<TrialFile>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ResultReply {
    Accepted,
    Rejected { reason: String },
}

impl WireMessage for ExperimentOffer {
    const KIND: u16 = 1;
    const NAME: &'static str = "experiment offer";
}
impl WireMessage for LeaseRequest {
    const KIND: u16 = 2;
    const NAME: &'static str = "lease request";
}
impl WireMessage for LeaseReply {
    const KIND: u16 = 3;
    const NAME: &'static str = "lease reply";
}
impl WireMessage for ResultReport {
    const KIND: u16 = 4;
    const NAME: &'static str = "result report";
}
impl WireMessage for ResultReply {
    const KIND: u16 = 5;
    const NAME: &'static str = "result reply";
}

/// `message` framed for the wire.
pub fn encode<T: WireMessage>(message: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&WIRE_MAGIC);
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.extend_from_slice(&T::KIND.to_le_bytes());
    // Serializing these plain structs into a Vec cannot fail.
    let body = bincode::serde::encode_to_vec(message, crate::codec::bincode_config()).unwrap_or_default();
    out.extend_from_slice(&body);
    out
}

/// Why bytes are not the message expected.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error("not an experiment message ({len} bytes)")]
    NotAMessage { len: usize },
    #[error("message version {found}, this build speaks {WIRE_VERSION}")]
    Version { found: u16 },
    #[error("message kind {found}, expected {expected} ({name})")]
    Kind { found: u16, expected: u16, name: &'static str },
    #[error("bad {name}: {source}")]
    Body { name: &'static str, source: bincode::error::DecodeError },
    #[error("{name} with {extra} trailing bytes")]
    TrailingBytes { name: &'static str, extra: usize },
}

/// The message in `bytes`, or why it is not a `T`. Never panics.
pub fn decode<T: WireMessage>(bytes: &[u8]) -> Result<T, WireError> {
    if bytes.len() < HEADER_LEN || bytes[..4] != WIRE_MAGIC {
        return Err(WireError::NotAMessage { len: bytes.len() });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != WIRE_VERSION {
        return Err(WireError::Version { found: version });
    }
    let kind = u16::from_le_bytes([bytes[6], bytes[7]]);
    if kind != T::KIND {
        return Err(WireError::Kind { found: kind, expected: T::KIND, name: T::NAME });
    }
    let (message, used) = crate::codec::decode_body::<T>(&bytes[HEADER_LEN..])
        .map_err(|source| WireError::Body { name: T::NAME, source })?;
    if HEADER_LEN + used != bytes.len() {
        return Err(WireError::TrailingBytes { name: T::NAME, extra: bytes.len() - HEADER_LEN - used });
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_garbage() {
        let r = ResultReport {
            lease_id: 7,
            worker: "w".into(),
            index: 3,
            attempt: 2,
            outcome: ReportedOutcome::Failed { reason: "x".into() },
            files: vec![TrialFile { name: "a".into(), bytes: vec![1, 2, 3] }],
        };
        let b = encode(&r);
        assert_eq!(decode::<ResultReport>(&b).unwrap(), r);
        assert!(matches!(decode::<LeaseReply>(&b), Err(WireError::Kind { found: 4, expected: 3, .. })));
        assert!(decode::<LeaseReply>(&b).unwrap_err().to_string().contains("kind"));
        assert!(decode::<ResultReport>(&b[..b.len() - 1]).is_err());
        assert!(decode::<ResultReport>(b"garbage!garbage").is_err());
        let g = LeaseReply::Granted(LeaseGrant {
            lease_id: 1,
            index: 2,
            key: "k".into(),
            attempt: 1,
            time_limit_s: 5.0,
        });
        assert_eq!(decode::<LeaseReply>(&encode(&g)).unwrap(), g);
    }
}
