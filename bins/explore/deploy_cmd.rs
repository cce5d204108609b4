//! `explore run --deploy processes`: the four nodes as processes that talk over Zenoh, started
//! and supervised by this process, which also hosts the embedded Zenoh router (or joins one with
//! `--connect`).

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use explore::config::TrialConfig;
use explore::message::TrialStatus;
use explore::runtime::{TrialResult, TrialSetup};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DeployMode {
    /// All nodes in this thread, as fast as the CPU allows
    InProcess,
    /// One process per node (explore-sensor, -drive, -slam, -explorer) talking over Zenoh
    Processes,
}

#[derive(Debug, Clone, Args)]
pub struct DeployArgs {
    /// Where the nodes run
    #[arg(long, value_enum, default_value = "in-process")]
    pub deploy: DeployMode,
    /// processes: join this Zenoh router (e.g. a zenohd on tcp/HOST:7447) instead of embedding one
    #[arg(long)]
    pub connect: Option<String>,
    /// processes: the embedded router's endpoint [default: tcp/127.0.0.1:7447, or a free port if
    /// that is taken]
    #[arg(long)]
    pub listen: Option<String>,
    /// processes: Zenoh configuration file (JSON5) for the launcher's session
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// processes: trial id, the second segment of every key [default: <world>-<strategy>-seed<seed>]
    #[arg(long)]
    pub trial: Option<String>,
    /// processes: robot name, the third segment of every key
    #[arg(long, default_value = "robot1")]
    pub robot: String,
    /// processes: seconds without a recorded tick after which the chain counts as stalled
    #[arg(long, default_value_t = 30.0)]
    pub stall_timeout_s: f64,
    /// processes: start no node process; wait for nodes started by hand or on other machines
    #[arg(long)]
    pub external_nodes: bool,
}

#[cfg(not(feature = "zenoh"))]
pub fn run_processes(
    _args: &DeployArgs,
    _config: &TrialConfig,
    _setup: &TrialSetup,
    _out: &Path,
    _on_status: impl FnMut(&TrialStatus),
) -> Result<TrialResult> {
    bail!("--deploy processes: this build has no Zenoh support (build with the default `zenoh` feature)")
}

#[cfg(feature = "zenoh")]
pub use imp::run_processes;

#[cfg(feature = "zenoh")]
mod imp {
    use super::*;
    use anyhow::Context;
    use explore::transport::{
        DeployFailure, LaunchOptions, NodeProcesses, SessionOptions, close_bounded, open_session,
        run_launcher, spawn_signal_handler, validate_key_segment,
    };
    use std::time::Duration;
    use tokio_util::sync::CancellationToken;

    fn free_loopback_port() -> Result<u16> {
        let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free loopback port")?;
        Ok(l.local_addr()?.port())
    }

    /// The embedded router's endpoint: `--listen`, else 7447 on loopback if free, else a free port.
    fn embedded_endpoint(listen: Option<&str>) -> Result<String> {
        if let Some(l) = listen {
            return Ok(l.to_string());
        }
        let port = match std::net::TcpListener::bind("127.0.0.1:7447") {
            Ok(_) => 7447,
            Err(_) => free_loopback_port()?,
        };
        Ok(format!("tcp/127.0.0.1:{port}"))
    }

    pub fn run_processes(
        args: &DeployArgs,
        config: &TrialConfig,
        setup: &TrialSetup,
        out: &Path,
        on_status: impl FnMut(&TrialStatus),
    ) -> Result<TrialResult> {
        if !(args.stall_timeout_s.is_finite() && args.stall_timeout_s > 0.0) {
            bail!("--stall-timeout-s must be a positive number of seconds, got {}", args.stall_timeout_s);
        }
        let trial = args.trial.clone().unwrap_or_else(|| {
            let stem = Path::new(&config.world)
                .file_stem()
                .map_or("world".into(), |s| s.to_string_lossy().into_owned());
            format!("{stem}-{}-seed{}", config.strategy, config.seed)
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
                .collect()
        });
        validate_key_segment("--trial", &trial).map_err(anyhow::Error::msg)?;
        validate_key_segment("--robot", &args.robot).map_err(anyhow::Error::msg)?;
        let (session_options, node_endpoint) = match &args.connect {
            Some(c) => (
                SessionOptions {
                    connect: vec![c.clone()],
                    config_file: args.zenoh_config.clone(),
                    ..SessionOptions::default()
                },
                c.clone(),
            ),
            None => {
                let e = embedded_endpoint(args.listen.as_deref())?;
                (
                    SessionOptions {
                        listen: vec![e.clone()],
                        config_file: args.zenoh_config.clone(),
                        mode: Some("router".into()),
                        ..SessionOptions::default()
                    },
                    e,
                )
            }
        };
        session_options.zenoh_config().context("--deploy processes")?;
        let node_dir = std::env::current_exe()
            .context("locating this executable")?
            .parent()
            .map(Path::to_path_buf)
            .context("locating the node binaries")?;
        let mut options = LaunchOptions::new(&trial, &args.robot);
        options.stall_timeout = Duration::from_secs_f64(args.stall_timeout_s);
        let runtime = explore::transport::zenoh_runtime().context("starting the tokio runtime")?;
        tell!(
            "zenoh: trial keys explore/{trial}/{}/…, nodes connect to {node_endpoint} (watch with: explore watch --connect {node_endpoint} {trial})",
            args.robot
        );
        let outcome = runtime.block_on(async {
            let cancel = CancellationToken::new();
            spawn_signal_handler(cancel.clone());
            let session = open_session(&session_options).await.context("--deploy processes")?;
            // Spawned from this (the main) thread, which lives until the process ends: the
            // children's parent-death signal is tied to it.
            let mut children = if args.external_nodes {
                NodeProcesses::default()
            } else {
                NodeProcesses::spawn(&node_dir, &trial, &args.robot, &node_endpoint)
                    .context("--deploy processes")?
            };
            let outcome =
                run_launcher(&session, config, setup, &options, &mut children, cancel, on_status).await;
            let grace = if outcome.is_ok() { Duration::from_secs(10) } else { Duration::ZERO };
            children.reap(grace);
            close_bounded(&session).await;
            anyhow::Ok(outcome)
        });
        runtime.shutdown_timeout(Duration::from_secs(1));
        let outcome = match outcome? {
            Ok(o) => o,
            Err(DeployFailure { error, partial: Some(partial) }) => {
                // What the trial had done is kept: summary.json (termination `error`, the error
                // as its detail), the trajectory and TUM files, the map so far.
                let files = explore::output::write_trial_outputs(out, &partial)
                    .with_context(|| format!("{error}; and writing the partial results failed"))?;
                bail!(
                    "{error}\n(the {} ticks recorded until then are in {}: {} files, termination `error`)",
                    partial.summary.ticks,
                    out.display(),
                    files.len()
                );
            }
            Err(DeployFailure { error, partial: None }) => return Err(error.into()),
        };
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let path = out.join("deploy.json");
        let tmp = out.join(".deploy.json.tmp");
        let json = serde_json::to_string_pretty(&outcome.report)?;
        std::fs::write(&tmp, format!("{json}\n"))
            .and_then(|()| std::fs::rename(&tmp, &path))
            .with_context(|| format!("writing {}", path.display()))?;
        let r = &outcome.report;
        tell!(
            "deploy: {:.0} ticks/s, {:.0} payload bytes/tick, scan→cmd latency median {:.3} ms, p99 {:.3} ms; wrote {}",
            r.ticks_per_s,
            r.payload_bytes_per_tick,
            r.scan_to_cmd_latency.median_us / 1e3,
            r.scan_to_cmd_latency.p99_us / 1e3,
            path.display()
        );
        for (name, n) in &r.nodes {
            tell!(
                "deploy: {name:<8} VmRSS {:>7} KiB  VmHWM {:>7} KiB  input latency median {:.3} ms  rejected {}",
                n.vm_rss_kib,
                n.vm_hwm_kib,
                n.input_latency.median_us / 1e3,
                n.rejected.total()
            );
        }
        Ok(outcome.result)
    }
}
