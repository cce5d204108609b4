//! The node processes a launcher starts on its own host (`explore run --deploy processes`): one
//! `explore-<node>` binary per node, found in one folder, each tied to the launcher's life. The
//! launcher watches them through [`NodeSupervisor`] and reaps them when the trial ends.

use super::{NodeId, NodeSupervisor};
use crate::codec::{TRIAL_KEY_ENV, TrialKey};
use crate::process::{ChildProcess, reap_all};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Where each node a launcher starts listens for its peers (issue 16: direct links): a port the
/// system picks on the loopback interface, which Zenoh's gossip tells the other nodes, so that
/// each node links to every other one and a message of the chain makes one hop instead of two
/// through the router. A listener on loopback is reached only from this host, and every payload
/// still has to verify under the trial's key.
pub const NODE_PEER_LISTEN: &str = "tcp/127.0.0.1:0";

/// How long a node may take to exit after SIGTERM before it is killed.
pub const NODE_TERM_GRACE: Duration = Duration::from_secs(3);

/// Why the node processes could not be started.
#[derive(Debug, thiserror::Error)]
pub enum NodeProcessError {
    #[error("{} not found (build every binary: cargo build --release --bins)", .0.display())]
    Missing(PathBuf),
    #[error("cannot start {}: {source}", .exe.display())]
    Spawn { exe: PathBuf, source: std::io::Error },
}

/// The node processes this launcher started (none when the nodes run elsewhere).
#[derive(Default)]
pub struct NodeProcesses {
    running: Vec<(NodeId, ChildProcess)>,
}

impl NodeSupervisor for NodeProcesses {
    fn exited(&mut self) -> Option<(NodeId, String)> {
        for (node, child) in &mut self.running {
            if let Ok(Some(status)) = child.try_wait() {
                return Some((*node, status.to_string()));
            }
        }
        None
    }
}

/// How the nodes a launcher starts join the Zenoh network.
#[derive(Debug, Clone, Copy)]
pub struct NodeNetwork<'a> {
    /// The router's endpoint, which every node connects to.
    pub endpoint: &'a str,
    /// A Zenoh configuration file for the nodes (e.g. a client certificate).
    pub zenoh_config: Option<&'a Path>,
    /// Zenoh's link lease (see [`super::SessionOptions::link_lease`]).
    pub link_lease: Option<Duration>,
    /// Where each node listens for direct links to the others (peer mode; each waits for its
    /// links to the other three before it joins the trial), or `None`: clients of the router.
    pub peer_listen: Option<&'a str>,
}

impl NodeProcesses {
    /// Starts `node_dir/explore-<node>` for each of [`NodeId::ALL`], joined to the Zenoh network as
    /// `network` says, for `trial`/`robot`, with the trial's `key` in its environment
    /// ([`TRIAL_KEY_ENV`]; not on its command line, which every user of the machine can read).
    /// Each gets SIGTERM when the calling thread dies, however it dies (`PR_SET_PDEATHSIG`): call
    /// this from a thread that lives as long as the launcher (the main thread). Nodes already
    /// started are reaped if a later one cannot start.
    pub fn spawn(
        node_dir: &Path,
        trial: &str,
        robot: &str,
        network: &NodeNetwork<'_>,
        key: &TrialKey,
    ) -> Result<Self, NodeProcessError> {
        let NodeNetwork { endpoint, zenoh_config, link_lease, peer_listen } = *network;
        let mut started = Self::default();
        for node in NodeId::ALL {
            let name = node.as_str();
            let exe = node_dir.join(format!("explore-{name}"));
            if !exe.is_file() {
                return Err(NodeProcessError::Missing(exe));
            }
            let mut cmd = Command::new(&exe);
            cmd.args(["--trial", trial, "--robot", robot, "--connect", endpoint])
                .args(peer_listen.iter().flat_map(|l| {
                    let peers = (NodeId::ALL.len() - 1).to_string();
                    ["--listen".to_string(), l.to_string(), "--await-peer-links".to_string(), peers]
                }))
                .args(
                    zenoh_config.iter().flat_map(|c| [std::ffi::OsStr::new("--zenoh-config"), c.as_os_str()]),
                )
                .args(
                    link_lease
                        .iter()
                        .flat_map(|l| ["--link-lease-s".to_string(), l.as_secs_f64().to_string()]),
                )
                .env(TRIAL_KEY_ENV, key.to_hex())
                .stdin(Stdio::null());
            let child = ChildProcess::spawn(&mut cmd, rustix::process::Signal::TERM)
                .map_err(|source| NodeProcessError::Spawn { exe: exe.clone(), source })?;
            started.running.push((node, child));
        }
        Ok(started)
    }

    /// Waits up to `grace` for every node to exit, then sends SIGTERM, waits up to
    /// [`NODE_TERM_GRACE`], then SIGKILLs what is left.
    pub fn reap(&mut self, grace: Duration) {
        let reaped = reap_all(self.running.iter_mut().map(|(_, c)| c), grace, NODE_TERM_GRACE);
        if reaped.killed > 0 {
            tracing::warn!(nodes = reaped.killed, "nodes ignored SIGTERM; killed them");
        }
        self.running.clear();
    }
}

impl Drop for NodeProcesses {
    fn drop(&mut self) {
        if !self.running.is_empty() {
            self.reap(Duration::ZERO);
        }
    }
}
