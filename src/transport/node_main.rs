//! The shared `main` of the four node binaries.

use super::chain_nodes::ChainNode;
use super::node_loop::{NodeLoopOptions, fetch_spec, run_node};
use super::session::{SessionOptions, open_session};
use super::{TransportError, TrialKeys};
use crate::codec::{TrialKey, TrialSpec, Verify};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Command line of a node binary.
#[derive(Debug, Parser)]
pub struct NodeCli {
    /// Trial id: the second segment of every key, `explore/<trial>/<robot>/…`
    #[arg(long)]
    pub trial: String,
    /// Robot name: the third segment of every key
    #[arg(long, default_value = "robot1")]
    pub robot: String,
    /// Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (makes the node a peer; repeatable)
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh configuration file (JSON5); --connect and --listen override its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// The node's configuration comes from the launcher's `explore/<trial>/<robot>/config`
    /// queryable; how long to wait for it, seconds
    #[arg(long, default_value_t = 30.0)]
    pub spec_timeout_s: f64,
    /// The trial's key (64 hex digits; `explore trial-key FILE` makes one): every payload is
    /// sealed with it and every input checked against it [default: the environment variable
    /// EXPLORE_TRIAL_KEY, which a launcher sets for the nodes it starts]
    #[arg(long)]
    pub trial_key_file: Option<PathBuf>,
    /// Seconds a link may carry nothing before it counts as lost (Zenoh's link lease,
    /// transport/link/tx/lease): how long a cut network takes to end the node [default: 10]
    #[arg(long)]
    pub link_lease_s: Option<f64>,
    /// Before joining the trial (declaring its liveliness token), wait until the session is linked
    /// directly to this many Zenoh peers, for at most 5 s: a launcher that starts its nodes as
    /// peers passes 3, so that the chain's first message already takes the direct links
    #[arg(long)]
    pub await_peer_links: Option<u32>,
}

/// Parses the command line, joins the trial, runs the node and exits with 0 when the trial ended
/// normally, 1 with a one-line `error:` otherwise.
pub fn node_main<N: ChainNode>(build: fn(&TrialSpec, TrialKey) -> Result<N, TransportError>) -> ExitCode {
    crate::runtime::return_large_blocks_to_os();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = NodeCli::parse();
    match run(cli, build) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: explore-{}: {e}", N::NODE.as_str());
            ExitCode::FAILURE
        }
    }
}

fn run<N: ChainNode>(
    cli: NodeCli,
    build: fn(&TrialSpec, TrialKey) -> Result<N, TransportError>,
) -> Result<(), TransportError> {
    let spec_timeout = match Duration::try_from_secs_f64(cli.spec_timeout_s) {
        Ok(d) if !d.is_zero() => d,
        _ => {
            return Err(TransportError::Config(format!(
                "--spec-timeout-s must be a positive number, got {}",
                cli.spec_timeout_s
            )));
        }
    };
    let trial_key =
        TrialKey::from_file_or_env(cli.trial_key_file.as_deref())?.ok_or(TransportError::NoTrialKey)?;
    let keys = TrialKeys::new(&cli.trial, &cli.robot)
        .map_err(|source| TransportError::SetupKeys { node: N::NODE.as_str(), source })?;
    let options = SessionOptions {
        connect: cli.connect,
        listen: cli.listen,
        config_file: cli.zenoh_config,
        mode: None,
        link_lease: match cli.link_lease_s {
            None => None,
            Some(s) => Some(Duration::try_from_secs_f64(s).map_err(|_| {
                TransportError::Config(format!("--link-lease-s must be a number of seconds, got {s}"))
            })?),
        },
    };
    // Validate before starting any thread: a bad endpoint or file is a start-up error.
    options.zenoh_config()?;
    let runtime = super::zenoh_runtime().map_err(|e| TransportError::Setup {
        node: N::NODE.as_str(),
        message: format!("tokio runtime: {e}"),
    })?;
    let result = runtime.block_on(async move {
        let cancel = CancellationToken::new();
        spawn_signal_handler(cancel.clone());
        let session = open_session(&options).await?;
        let loop_options =
            NodeLoopOptions { await_peer_links: cli.await_peer_links, ..NodeLoopOptions::default() };
        let result = async {
            let spec = tokio::select! {
                s = fetch_spec(&session, &keys, spec_timeout, Verify::Key(&trial_key)) => s?,
                _ = cancel.cancelled() => return Err(TransportError::Interrupted),
            };
            let node = build(&spec, trial_key)?;
            run_node(&session, &keys, node, cancel.clone(), &loop_options).await
        }
        .await;
        close_bounded(&session).await;
        let report = result?;
        tracing::info!(
            node = N::NODE.as_str(),
            ticks = report.ticks_stepped,
            rejected = report.rejected.total(),
            "done"
        );
        Ok(())
    });
    runtime.shutdown_timeout(Duration::from_secs(1));
    result
}

/// Closes a session, giving up after two seconds.
pub async fn close_bounded(session: &zenoh::Session) {
    if tokio::time::timeout(Duration::from_secs(2), session.close()).await.is_err() {
        tracing::warn!("the Zenoh session did not close within 2 s");
    }
}

/// Cancels `cancel` on SIGTERM or SIGINT; if the process has not ended three seconds later (a
/// publication blocked by a stalled network), exits it with status 130.
pub fn spawn_signal_handler(cancel: CancellationToken) {
    tokio::spawn(async move {
        let term = async {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut s) => {
                    s.recv().await;
                }
                Err(_) => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            _ = term => {},
            _ = tokio::signal::ctrl_c() => {},
            _ = cancel.cancelled() => return,
        }
        cancel.cancel();
        tokio::time::sleep(Duration::from_secs(3)).await;
        eprintln!("error: still shutting down 3 s after the signal; exiting");
        std::process::exit(130);
    });
}
