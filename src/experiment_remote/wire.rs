//! The messages between the supervisor and its remote workers, framed by the project's one
//! codec ([`crate::codec`]): its 32-byte header (kinds 15 to 19, run id, tick and send time 0),
//! the body in bincode 2 through serde, and an all-zero tag. They are not sealed: the experiment
//! has no shared key, and its network is guarded by the router's TLS and access rules
//! (`deploy/zenoh/`). `PROTOCOL.md` documents the layout.

use crate::codec::{self, CodecError, Header, MessageKind, SCHEMA_VERSION, Seal, Verify};
use crate::message::Tick;
use serde::{Deserialize, Serialize};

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

/// An experiment message: a codec [`codec::WireMessage`] whose header tick is 0.
pub trait WireMessage: codec::WireMessage {}

macro_rules! experiment_message {
    ($($t:ident),*) => {$(
        impl codec::WireMessage for $t {
            const KIND: MessageKind = MessageKind::$t;
            fn wire_tick(&self) -> Tick {
                0
            }
        }
        impl WireMessage for $t {}
    )*};
}
experiment_message!(ExperimentOffer, LeaseRequest, LeaseReply, ResultReport, ResultReply);

/// `message` framed for the wire (the same bytes every time: no send time).
pub fn encode<T: WireMessage>(message: &T) -> Vec<u8> {
    let header =
        Header { schema_version: SCHEMA_VERSION, kind: T::KIND, run_id: 0, tick: 0, sent_unix_ns: 0 };
    // Serializing these plain structs into a Vec cannot fail.
    codec::encode_with_header(message, header, Seal::Unsealed).unwrap_or_default()
}

/// The message in `bytes`, or why it is not a `T` (the codec's reasons: not a payload, another
/// schema version, another kind, a malformed body). Never panics.
pub fn decode<T: WireMessage>(bytes: &[u8]) -> Result<T, CodecError> {
    codec::decode::<T>(bytes, Some(0), Verify::Unchecked).map(|(_, message)| message)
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
        assert_eq!(
            decode::<LeaseReply>(&b).unwrap_err(),
            CodecError::WrongKind { expected: "LeaseReply", found: "ResultReport" }
        );
        assert_eq!(&b[..4], b"EXPL");
        assert_eq!(u16::from_le_bytes([b[6], b[7]]), 18);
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
