//! `explore worker`: pulls trials of an experiment from a supervisor over Zenoh
//! (`explore experiment FILE --listen tcp/HOST:PORT`), runs each as a child process
//! (`explore trial ...`, as the supervisor's local workers do), and sends back its result and
//! files ([`explore::experiment_remote::run_worker`]).

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment_remote::{WorkerOptions, run_worker, validate_worker_id};
use explore::transport::SessionOptions;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Args)]
pub struct WorkerArgs {
    /// The supervisor's Zenoh endpoint (its `explore experiment --listen`), e.g. tcp/HOST:7447
    #[arg(long)]
    pub connect: Option<String>,
    /// Trials run in parallel [default: the number of cores]
    #[arg(long)]
    pub slots: Option<usize>,
    /// Working directory: DIR/<experiment>-<id>/experiment.toml and trials/<index>/ [default: runs/worker]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Zenoh configuration file (JSON5); --connect overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// This worker's name in the supervisor's books and log [default: <host>-<pid>]
    #[arg(long)]
    pub id: Option<String>,
    /// Serve only the experiment whose file's SHA-256 starts with this
    #[arg(long)]
    pub experiment_sha256: Option<String>,
    /// Seconds to wait for a supervisor, at start and when it stops answering, before giving up
    /// (also the bound on delivering one result, tried again with growing pauses)
    #[arg(long, default_value_t = 60.0)]
    pub patience_s: f64,
    /// Seconds of silence after which the link to the supervisor counts as lost (Zenoh's link
    /// lease) [default: 10]
    #[arg(long)]
    pub link_lease_s: Option<f64>,
}

fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_else(|_| "worker".into());
    let name: String = raw.trim().chars().filter(|&c| explore::key_segment::is_segment_char(c)).collect();
    if name.is_empty() { "worker".into() } else { name }
}

pub fn worker(args: WorkerArgs) -> Result<()> {
    if args.connect.is_none() && args.zenoh_config.is_none() {
        bail!("--connect tcp/HOST:PORT (the supervisor's --listen endpoint) or --zenoh-config is required");
    }
    let slots = match args.slots {
        Some(0) => bail!("--slots must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if !(args.patience_s.is_finite() && args.patience_s > 0.0) {
        bail!("--patience-s must be a positive number of seconds, not {}", args.patience_s);
    }
    let id = args.id.clone().unwrap_or_else(|| format!("{}-{}", host_name(), std::process::id()));
    validate_worker_id(&id)?;
    let options = SessionOptions {
        connect: args.connect.iter().cloned().collect(),
        config_file: args.zenoh_config.clone(),
        link_lease: args.link_lease_s.map(|s| crate::seconds_flag("--link-lease-s", s)).transpose()?,
        ..SessionOptions::default()
    };
    options.zenoh_config()?;
    let options = WorkerOptions {
        session: options,
        id,
        slots,
        out: args.out.unwrap_or_else(|| PathBuf::from("runs/worker")),
        exe: std::env::current_exe().context("locating the explore binary")?,
        experiment_sha256: args.experiment_sha256,
        patience: crate::seconds_flag("--patience-s", args.patience_s)?,
    };
    // Polled once the worker has joined: until then, Ctrl-C ends the process as usual.
    let interrupt = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    let runtime = explore::transport::zenoh_runtime().context("starting the tokio runtime")?;
    let result = runtime.block_on(run_worker(options, interrupt, |event| tell!("{event}")));
    runtime.shutdown_timeout(Duration::from_secs(2));
    result?;
    Ok(())
}
