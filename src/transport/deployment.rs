//! One trial deployed as processes (`explore run --deploy processes`, and each trial of `explore
//! experiment --deploy processes`): the launcher in this process, the four nodes as child
//! processes that talk over Zenoh, through a router embedded here or one joined with `--connect`.

use super::{
    DeployFailure, DeployOutcome, InvalidKeySegment, LaunchOptions, NODE_PEER_LISTEN, NodeNetwork,
    NodeProcessError, NodeProcesses, SessionOptions, TransportError, close_bounded, open_session,
    open_session_listening, run_launcher, spawn_signal_handler, validate_key_segment, zenoh_runtime,
};
use crate::codec::TrialKey;
use crate::config::TrialConfig;
use crate::message::TrialStatus;
use crate::output::{OutputError, write_trial_outputs};
use crate::runtime::TrialSetup;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// The embedded router's port when nothing else is asked for and it is free: Zenoh's own
/// default (zenohd listens on 7447).
pub const DEFAULT_ROUTER_PORT: u16 = 7447;
/// How long node processes may take to exit after a trial that ended well (they send their final
/// reports first); after a failure they are stopped at once.
const NODE_EXIT_GRACE: Duration = Duration::from_secs(10);
/// The launcher's report of a deployed trial, in its output directory.
pub const DEPLOY_REPORT_FILE: &str = "deploy.json";

/// Where the trial's Zenoh router is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RouterEndpoint {
    /// Join this router (e.g. a zenohd on `tcp/HOST:7447`); the nodes connect to it too.
    Connect(String),
    /// Embed a router listening on this endpoint (`tcp/HOST:0`: on a port the system picks).
    Listen(String),
    /// Embed a router on loopback: [`DEFAULT_ROUTER_PORT`] if free, else a port the system
    /// reports free, tried again on another port if it was taken meanwhile.
    EmbeddedLoopback,
}

/// How a trial is deployed.
#[derive(Debug, Clone)]
pub struct DeployOptions {
    pub router: RouterEndpoint,
    /// A Zenoh configuration file (JSON5) for the launcher's session.
    pub zenoh_config: Option<PathBuf>,
    /// The link lease of the launcher's session and of the node processes started here
    /// ([`SessionOptions::link_lease`]: how long a cut link takes to be noticed); `None`: Zenoh's.
    pub link_lease: Option<Duration>,
    /// A Zenoh configuration file for the node processes started here (their client certificate
    /// and password on a secured router, `deploy/zenoh/`); `None`: Zenoh's defaults.
    pub node_zenoh_config: Option<PathBuf>,
    /// The trial id and robot name: the second and third segments of every key.
    pub trial: String,
    pub robot: String,
    /// Time without a recorded tick after which the chain counts as stalled.
    pub stall_timeout: Duration,
    /// Start no node process: wait for nodes started by hand or on other machines.
    pub external_nodes: bool,
    /// The key every payload is sealed with. `None`: a fresh one, handed to the node processes
    /// started here (not allowed with `external_nodes`, whose nodes must be given it).
    pub trial_key: Option<TrialKey>,
    /// The directory holding the node binaries (`explore-sensor`, …).
    pub node_dir: PathBuf,
}

/// Why a deployed trial did not finish.
#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Key(#[from] InvalidKeySegment),
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("starting the tokio runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Nodes(#[from] NodeProcessError),
    /// The trial failed after ticks were recorded; what it had done is in `dir`.
    #[error(
        "{error}\n(the {ticks} ticks recorded until then are in {}: {files} files, termination `error`)",
        dir.display()
    )]
    FailedWithPartial { error: TransportError, ticks: u64, dir: PathBuf, files: usize },
    #[error("{error}; and writing the partial results failed: {write}")]
    PartialNotWritten { error: TransportError, write: OutputError },
    #[error(transparent)]
    Output(#[from] OutputError),
}

fn loopback_endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

fn router_options(
    zenoh_config: Option<&Path>,
    link_lease: Option<Duration>,
    listen: String,
) -> SessionOptions {
    SessionOptions {
        listen: vec![listen],
        config_file: zenoh_config.map(Path::to_path_buf),
        mode: Some("router".into()),
        link_lease,
        ..SessionOptions::default()
    }
}

/// Opens the session of a process that hosts a trial (the launcher, or an in-process trial that
/// publishes) as `router` says, with the configuration file `zenoh_config` and the link lease
/// `link_lease` ([`SessionOptions::link_lease`]); returns it with the endpoint that nodes and
/// monitors connect to.
pub async fn open_trial_session(
    router: &RouterEndpoint,
    zenoh_config: Option<&Path>,
    link_lease: Option<Duration>,
) -> Result<(zenoh::Session, String), DeployError> {
    match router {
        RouterEndpoint::Connect(c) => {
            let session_options = SessionOptions {
                connect: vec![c.clone()],
                config_file: zenoh_config.map(Path::to_path_buf),
                link_lease,
                ..SessionOptions::default()
            };
            Ok((open_session(&session_options).await?, c.clone()))
        }
        RouterEndpoint::Listen(l) => {
            let (session, mut bound) =
                open_session_listening(&router_options(zenoh_config, link_lease, l.clone())).await?;
            Ok((session, bound.remove(0)))
        }
        RouterEndpoint::EmbeddedLoopback => {
            let port = if std::net::TcpListener::bind(("127.0.0.1", DEFAULT_ROUTER_PORT)).is_ok() {
                DEFAULT_ROUTER_PORT
            } else {
                0
            };
            match open_session_listening(&router_options(zenoh_config, link_lease, loopback_endpoint(port)))
                .await
            {
                Ok((session, mut bound)) => Ok((session, bound.remove(0))),
                // Zenoh's default port was taken between the check and the bind: a free one.
                Err(_) if port != 0 => {
                    let options = router_options(zenoh_config, link_lease, loopback_endpoint(0));
                    let (session, mut bound) = open_session_listening(&options).await?;
                    Ok((session, bound.remove(0)))
                }
                Err(e) => Err(e.into()),
            }
        }
    }
}

/// Runs the trial of `config` on `setup` deployed as processes and writes its launcher report
/// ([`DEPLOY_REPORT_FILE`]) into `out`; `on_ready` is told the endpoint the nodes connect to
/// once the router is up (before any node starts). A trial that fails after recording ticks
/// writes what it had (summary with termination `error`, trajectories, map) into `out` first.
/// Stops on SIGINT or SIGTERM like a node does. Spawn from a thread that lives as long as the
/// trial: the node processes' parent-death signal is tied to it.
pub fn run_deployed(
    options: &DeployOptions,
    config: &TrialConfig,
    setup: &TrialSetup,
    out: &Path,
    on_ready: impl FnOnce(&str),
    on_status: impl FnMut(&TrialStatus),
) -> Result<DeployOutcome, DeployError> {
    if options.stall_timeout.is_zero() {
        return Err(DeployError::Invalid("the stall timeout must be positive".into()));
    }
    validate_key_segment("--trial", &options.trial)?;
    validate_key_segment("--robot", &options.robot)?;
    let key = match (&options.trial_key, options.external_nodes) {
        (Some(k), _) => k.clone(),
        (None, false) => TrialKey::generate().map_err(TransportError::TrialKey)?,
        (None, true) => {
            return Err(DeployError::Invalid(
                "nodes started elsewhere need the trial's key: pass --trial-key-file FILE to the launcher and to every node (make one with `explore trial-key FILE`)".into(),
            ));
        }
    };
    if let Some(file) = &options.node_zenoh_config {
        // The nodes' configuration is checked here, once, before any process starts.
        let connect = match &options.router {
            RouterEndpoint::Connect(e) | RouterEndpoint::Listen(e) => vec![e.clone()],
            RouterEndpoint::EmbeddedLoopback => Vec::new(),
        };
        let nodes = SessionOptions { connect, config_file: Some(file.clone()), ..SessionOptions::default() };
        nodes.zenoh_config()?;
    }
    let mut launch = LaunchOptions::new(&options.trial, &options.robot, key.clone());
    launch.stall_timeout = options.stall_timeout;
    let runtime = zenoh_runtime().map_err(DeployError::Runtime)?;
    let outcome = runtime.block_on(async {
        let cancel = CancellationToken::new();
        spawn_signal_handler(cancel.clone());
        let (session, node_endpoint) =
            open_trial_session(&options.router, options.zenoh_config.as_deref(), options.link_lease).await?;
        on_ready(&node_endpoint);
        // The nodes link to each other directly where that takes no configuration of its own:
        // on loopback, beside the launcher's own router. With a Zenoh configuration for the
        // nodes (certificates, access rules) or a router elsewhere, they stay its clients.
        let own_router = !matches!(options.router, RouterEndpoint::Connect(_));
        let peer_listen = (own_router && options.node_zenoh_config.is_none()).then_some(NODE_PEER_LISTEN);
        let mut children = if options.external_nodes {
            NodeProcesses::default()
        } else {
            match NodeProcesses::spawn(
                &options.node_dir,
                &options.trial,
                &options.robot,
                &NodeNetwork {
                    endpoint: &node_endpoint,
                    zenoh_config: options.node_zenoh_config.as_deref(),
                    link_lease: options.link_lease,
                    peer_listen,
                },
                &key,
            ) {
                Ok(c) => c,
                Err(e) => {
                    close_bounded(&session).await;
                    return Err(e.into());
                }
            }
        };
        let outcome = run_launcher(&session, config, setup, &launch, &mut children, cancel, on_status).await;
        children.reap(if outcome.is_ok() { NODE_EXIT_GRACE } else { Duration::ZERO });
        close_bounded(&session).await;
        Ok::<_, DeployError>(outcome)
    });
    runtime.shutdown_timeout(Duration::from_secs(1));
    let outcome = match outcome? {
        Ok(o) => o,
        Err(DeployFailure { error, partial: Some(partial) }) => {
            return Err(match write_trial_outputs(out, &partial) {
                Ok(files) => DeployError::FailedWithPartial {
                    error,
                    ticks: partial.summary.ticks,
                    dir: out.to_path_buf(),
                    files: files.len(),
                },
                Err(write) => DeployError::PartialNotWritten { error, write },
            });
        }
        Err(DeployFailure { error, partial: None }) => return Err(error.into()),
    };
    let json =
        serde_json::to_string_pretty(&outcome.report).map_err(|e| DeployError::Invalid(e.to_string()))?;
    std::fs::create_dir_all(out).map_err(|source| OutputError::Io { path: out.to_path_buf(), source })?;
    crate::output::write_atomically(out, DEPLOY_REPORT_FILE, format!("{json}\n").as_bytes())?;
    Ok(outcome)
}
