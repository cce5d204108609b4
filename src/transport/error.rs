//! [`TransportError`]: what ends a node, the launcher or a monitor of the Zenoh deployment.

use super::InvalidKeySegment;
use crate::codec::CodecError;
use crate::message::Tick;

/// What ends a node, the launcher or a monitor.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("invalid Zenoh configuration: {0}")]
    Config(String),
    #[error("cannot open the Zenoh session ({endpoints}): {message}")]
    Open { endpoints: String, message: String },
    #[error("cannot declare {what} on {key}: {message}")]
    Declare { what: &'static str, key: String, message: String },
    #[error("cannot publish on {key}: {message}")]
    Publish { key: String, message: String },
    #[error("no trial specification on {key} within {waited_s:.1} s (is the launcher running?)")]
    NoSpec { key: String, waited_s: f64 },
    #[error(
        "the {replies} trial specification(s) on {key} do not verify under this node's trial key (a launcher with another key, or a forgery)"
    )]
    SpecUnauthenticated { key: String, replies: u64 },
    #[error(
        "no trial key: pass --trial-key-file FILE or set {}, holding the launcher's key (made with `explore trial-key FILE`)",
        crate::codec::TRIAL_KEY_ENV
    )]
    NoTrialKey,
    #[error(transparent)]
    TrialKey(#[from] crate::codec::TrialKeyError),
    #[error("bad payload on {key}: {source}")]
    Payload { key: String, source: CodecError },
    /// The trial or robot name of the launcher cannot be a key segment.
    #[error("invalid Zenoh configuration: {0}")]
    Keys(InvalidKeySegment),
    #[error("cannot set up node {node}: {message}")]
    Setup { node: &'static str, message: String },
    /// The trial or robot name of a node cannot be a key segment.
    #[error("cannot set up node {node}: {source}")]
    SetupKeys { node: &'static str, source: InvalidKeySegment },
    #[error("node {node} is gone (its liveliness token went away) at tick {tick}")]
    PeerLost { node: String, tick: Tick },
    #[error("node {node} exited ({status}) at tick {tick}")]
    NodeExited { node: String, status: String, tick: Tick },
    #[error("the chain stalled at tick {tick}: no output of node {node} ({missing}) for {waited_s:.1} s")]
    Stall { node: &'static str, missing: &'static str, tick: Tick, waited_s: f64 },
    #[error("nodes {missing:?} did not join within {waited_s:.1} s")]
    StartTimeout { missing: Vec<String>, waited_s: f64 },
    #[error("no final report from node(s) {missing:?} within {waited_s:.1} s")]
    NoReport { missing: Vec<String>, waited_s: f64 },
    #[error("interrupted")]
    Interrupted,
}
