//! The node processes a launcher starts on its own host (`explore run --deploy processes`): one
//! `explore-<node>` binary per node, found in one folder, each tied to the launcher's life. The
//! launcher watches them through [`NodeSupervisor`] and reaps them when the trial ends.

use super::{NodeId, NodeSupervisor};
use crate::codec::{TRIAL_KEY_ENV, TrialKey};
use crate::process::{ChildProcess, reap_all};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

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

impl NodeProcesses {
    /// Starts `node_dir/explore-<node>` for each of [`NodeId::ALL`], connected to `endpoint` (with
    /// the Zenoh configuration file `zenoh_config`, e.g. a client certificate, and the link lease
    /// `link_lease`), for `trial`/`robot`, with the trial's `key` in its environment
    /// ([`TRIAL_KEY_ENV`]; not on its command line, which every user of the machine can read).
    /// Each gets SIGTERM when the calling thread dies, however it dies (`PR_SET_PDEATHSIG`): call
    /// this from a thread that lives as long as the launcher (the main thread). Nodes already
    /// started are reaped if a later one cannot start.
    pub fn spawn(
        node_dir: &Path,
        trial: &str,
        robot: &str,
        endpoint: &str,
        zenoh_config: Option<&Path>,
        link_lease: Option<Duration>,
        key: &TrialKey,
    ) -> Result<Self, NodeProcessError> {
        let mut started = Self::default();
        for node in NodeId::ALL {
            let name = node.as_str();
            let exe = node_dir.join(format!("explore-{name}"));
            if !exe.is_file() {
                return Err(NodeProcessError::Missing(exe));
            }
            let mut cmd = Command::new(&exe);
            cmd.args(["--trial", trial, "--robot", robot, "--connect", endpoint])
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
