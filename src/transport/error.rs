//! [`TransportError`]: what ends a node, the launcher or a monitor of the Zenoh deployment.

use super::InvalidKeySegment;
use crate::codec::CodecError;
use crate::message::Tick;
use crate::trial_keys::NodeId;
use std::fmt;

/// Whom a node or the launcher lost before the trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// A node of the chain: its liveliness token went away.
    Node(NodeId),
    /// The launcher: its liveliness token went away.
    Launcher,
    /// This process's own Zenoh session: the channel of its subscriptions closed.
    Session,
}

impl Peer {
    /// The peer a liveliness token under `<prefix>/node/` names, if it is one of the trial's.
    pub fn from_token_name(name: &str) -> Option<Self> {
        match name {
            "launcher" => Some(Peer::Launcher),
            _ => NodeId::from_name(name).map(Peer::Node),
        }
    }

    fn how(self) -> &'static str {
        match self {
            Peer::Node(_) | Peer::Launcher => "its liveliness token went away",
            Peer::Session => "the channel of its subscriptions closed",
        }
    }
}

impl fmt::Display for Peer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Peer::Node(node) => write!(f, "node {node}"),
            Peer::Launcher => f.write_str("the launcher"),
            Peer::Session => f.write_str("the Zenoh session"),
        }
    }
}

/// Nodes an error names, in node order (`sensor, slam`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeList(pub Vec<NodeId>);

impl fmt::Display for NodeList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, node) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{node}")?;
        }
        Ok(())
    }
}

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
    #[error("{peer} is gone ({}) at tick {tick}", .peer.how())]
    PeerLost { peer: Peer, tick: Tick },
    #[error("node {node} exited ({status}) at tick {tick}")]
    NodeExited { node: NodeId, status: String, tick: Tick },
    #[error("the chain stalled at tick {tick}: no output of node {node} ({missing}) for {waited_s:.1} s")]
    Stall { node: &'static str, missing: &'static str, tick: Tick, waited_s: f64 },
    #[error("nodes {missing} did not join within {waited_s:.1} s")]
    StartTimeout { missing: NodeList, waited_s: f64 },
    #[error("no final report from node(s) {missing} within {waited_s:.1} s")]
    NoReport { missing: NodeList, waited_s: f64 },
    #[error("interrupted")]
    Interrupted,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peers_and_node_lists_name_themselves() {
        assert_eq!(Peer::from_token_name("slam"), Some(Peer::Node(NodeId::Slam)));
        assert_eq!(Peer::from_token_name("launcher"), Some(Peer::Launcher));
        // A token that is none of the trial's peers ends nothing.
        assert_eq!(Peer::from_token_name("stranger"), None);
        let lost = TransportError::PeerLost { peer: Peer::Node(NodeId::Slam), tick: 7 };
        assert_eq!(lost.to_string(), "node slam is gone (its liveliness token went away) at tick 7");
        let closed = TransportError::PeerLost { peer: Peer::Session, tick: 3 };
        assert_eq!(
            closed.to_string(),
            "the Zenoh session is gone (the channel of its subscriptions closed) at tick 3"
        );
        let missing = NodeList(vec![NodeId::Sensor, NodeId::Explorer]);
        let e = TransportError::StartTimeout { missing, waited_s: 20.0 };
        assert_eq!(e.to_string(), "nodes sensor, explorer did not join within 20.0 s");
    }
}
