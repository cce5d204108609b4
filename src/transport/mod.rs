//! The Zenoh deployment: each node in its own process, talking only through key expressions under
//! one prefix per trial, `explore/<trial>/<robot>/…` ([`TrialKeys`]). A node acts on the inputs of
//! tick `k` only when all of them are there and publishes tick `k`'s outputs ([`run_node`]), so
//! nothing depends on arrival order or timing; the launcher ([`run_launcher`]) serves the trial
//! specification, starts the chain, keeps the books with [`crate::runtime::TrialRecord`], and
//! ends a stalled chain with an error that names the node and the tick. Payloads are the
//! [`crate::codec`]'s. `PROTOCOL.md` documents the key space and the byte layouts.

mod chain_nodes;
mod deployment;
mod error;
#[cfg(feature = "foxglove")]
mod foxglove_bridge;
mod launcher;
mod lockstep;
mod node_loop;
#[cfg(test)]
mod node_loop_tests;
mod node_main;
mod node_processes;
mod node_reports;
mod security_config;
mod session;
mod trial_monitor;
mod trial_publisher;

pub use crate::trial_keys::{
    Channel, FINAL_REPORT_PARAMETER, InvalidKeySegment, NodeId, TrialKeys, default_trial_id,
    validate_key_segment,
};
pub use chain_nodes::{
    ChainNode, DriveChain, ExplorerChain, SensorChain, SlamChain, StepOutputs, TickInputs,
};
pub use deployment::{
    DEFAULT_ROUTER_PORT, DEPLOY_REPORT_FILE, DeployError, DeployOptions, RouterEndpoint, open_trial_session,
    run_deployed,
};
pub use error::{NodeList, Peer, TransportError};
#[cfg(feature = "foxglove")]
pub use foxglove_bridge::{
    MONITOR_SAMPLE_QUEUE, MonitorError, MonitorEvent, MonitorOptions, MonitorSummary, run_monitor,
};
pub use launcher::{
    DeployFailure, DeployOutcome, DeployReport, LaunchOptions, NodeSupervisor, new_run_id, run_launcher,
};
pub use lockstep::TickBuffer;
pub use node_loop::{NodeLoopOptions, fetch_spec, run_node};
pub use node_main::{NodeCli, close_bounded, node_main, spawn_signal_handler};
pub use node_processes::{NODE_PEER_LISTEN, NODE_TERM_GRACE, NodeNetwork, NodeProcessError, NodeProcesses};
pub use security_config::{FILE_KEYS as SECURITY_FILE_KEYS, check_security};
pub use session::{
    FREE_PORT_TRIES, SessionOptions, ZENOH_LINK_LEASE, open_session, open_session_listening, zenoh_runtime,
};
pub use trial_monitor::{DEFAULT_WATCH_ROBOT, WatchEnd, WatchError, WatchEvent, WatchOptions, watch_trial};
pub use trial_publisher::{PUBLISHER_QUERY_QUEUE, PublishSummary, TrialPublisher};
