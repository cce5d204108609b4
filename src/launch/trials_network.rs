//! [`TrialsNetwork`]: the Zenoh network the trials of a `publish = true` experiment are put on
//! while they run: the remote workers' (the supervisor's `--listen`), or a router this process
//! hosts on loopback for the run.

use crate::transport::{DeployError, RouterEndpoint, open_trial_session, zenoh_runtime};

/// Why the trials of a `publish = true` experiment have no network to go on.
#[derive(Debug, thiserror::Error)]
pub enum TrialsNetworkError {
    #[error("publish = true with --zenoh-config needs --listen, the endpoint the trials publish on")]
    NoListen,
    #[error(
        "publish = true with local workers needs --listen with a port (its trials connect to it before it is bound), not {0}"
    )]
    UnboundPort(String),
    #[error("starting the tokio runtime: {0}")]
    Runtime(std::io::Error),
    #[error("publish = true: hosting the trials' Zenoh router: {0}")]
    Router(#[source] DeployError),
}

/// The endpoint the trials publish on, and the router behind it while this process hosts one.
pub struct TrialsNetwork {
    pub endpoint: String,
    /// The hosted router's session and the runtime it runs on; closed when dropped.
    _router: Option<(tokio::runtime::Runtime, zenoh::Session)>,
}

impl TrialsNetwork {
    /// The remote workers' network at the supervisor's `listen` endpoint. Local workers' trials
    /// connect to it before the supervisor has bound it, so with `local_workers` it must name
    /// its port (not `:0`).
    pub fn remote_workers(listen: Option<&str>, local_workers: usize) -> Result<Self, TrialsNetworkError> {
        let endpoint = listen.ok_or(TrialsNetworkError::NoListen)?.to_owned();
        if endpoint.ends_with(":0") && local_workers > 0 {
            return Err(TrialsNetworkError::UnboundPort(endpoint));
        }
        Ok(Self { endpoint, _router: None })
    }

    /// A router of this process's own, on a free loopback port.
    pub fn hosted() -> Result<Self, TrialsNetworkError> {
        let runtime = zenoh_runtime().map_err(TrialsNetworkError::Runtime)?;
        let (session, endpoint) = runtime
            .block_on(open_trial_session(&RouterEndpoint::EmbeddedLoopback, None, None))
            .map_err(TrialsNetworkError::Router)?;
        Ok(Self { endpoint, _router: Some((runtime, session)) })
    }

    /// The remote workers' network when the experiment serves them (`remote`), else a hosted
    /// router.
    pub fn for_experiment(
        remote: bool,
        listen: Option<&str>,
        local_workers: usize,
    ) -> Result<Self, TrialsNetworkError> {
        if remote { Self::remote_workers(listen, local_workers) } else { Self::hosted() }
    }

    /// What a user is told of it: where to watch the trials.
    pub fn announcement(&self) -> String {
        match self.endpoint.ends_with(":0") {
            true => "zenoh: the trials are published on the workers' network while they run".into(),
            false => format!(
                "zenoh: the trials are published on {0} while they run (explore monitor --connect {0})",
                self.endpoint
            ),
        }
    }
}
