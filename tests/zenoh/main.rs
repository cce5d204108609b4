//! The integration tests over Zenoh (loopback, multicast scouting off, each test on its own
//! port), in one test binary: the node processes of a deployed trial (`deploy`), the
//! experiment's remote workers (`workers`), and both across hosts made of network namespaces
//! (`multihost`).
#![cfg(feature = "zenoh")]

#[path = "../common/mod.rs"]
mod common;
#[cfg(feature = "foxglove")]
#[path = "../common/foxglove_client.rs"]
mod foxglove_client;

mod deploy;
mod experiment_processes;
mod monitor;
/// Several hosts as network namespaces: links cut and restored, a supervisor killed and resumed.
mod multihost;
mod workers;
