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
    /// processes and --publish: join this Zenoh router (e.g. a zenohd on tcp/HOST:7447) instead of embedding one
    #[arg(long)]
    pub connect: Option<String>,
    /// processes and --publish: the embedded router's endpoint [default: tcp/127.0.0.1:7447, or a free port if
    /// that is taken]
    #[arg(long)]
    pub listen: Option<String>,
    /// processes and --publish: Zenoh configuration file (JSON5) for the launcher's session
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// processes: Zenoh configuration file for the node processes started here (on a secured
    /// router: deploy/zenoh/client.json5 made out for the node role)
    #[arg(long)]
    pub node_zenoh_config: Option<PathBuf>,
    /// trial id, the second segment of every key [default: <world>-<strategy>-seed<seed>]
    #[arg(long)]
    pub trial: Option<String>,
    /// robot name, the third segment of every key (and of a recording's and a live view's topics)
    #[arg(long, default_value = explore::trial_keys::DEFAULT_ROBOT)]
    pub robot: String,
    /// processes: seconds without a recorded tick after which the chain counts as stalled
    #[arg(long, default_value_t = 30.0)]
    pub stall_timeout_s: f64,
    /// processes: start no node process; wait for nodes started by hand or on other machines
    /// (needs --trial-key-file, given to those nodes too)
    #[arg(long)]
    pub external_nodes: bool,
    /// processes: seconds a link may carry nothing before it counts as lost (Zenoh's link lease),
    /// for the launcher and the nodes it starts: how long a cut network takes to end the trial
    /// [default: 10]
    #[arg(long, value_name = "S")]
    pub link_lease_s: Option<f64>,
    /// --publish: hold the trial before its first tick until something subscribes to it (explore
    /// watch, explore monitor), at most S seconds, then start anyway
    #[arg(long, value_name = "S")]
    pub wait_for_watcher_s: Option<f64>,
    /// processes and --publish: seal every payload with this trial key (`explore trial-key FILE`
    /// makes one) [default: a fresh key, handed to the node processes started here]
    #[arg(long)]
    pub trial_key_file: Option<PathBuf>,
}

#[cfg(feature = "zenoh")]
impl DeployArgs {
    /// The key of --trial-key-file, if given.
    pub fn trial_key(&self) -> Result<Option<explore::codec::TrialKey>> {
        use anyhow::Context;
        self.trial_key_file
            .as_deref()
            .map(explore::codec::TrialKey::read_file)
            .transpose()
            .context("--trial-key-file")
    }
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
pub fn run_processes(
    args: &DeployArgs,
    config: &TrialConfig,
    setup: &TrialSetup,
    out: &Path,
    on_status: impl FnMut(&TrialStatus),
) -> Result<TrialResult> {
    use anyhow::Context;
    use explore::transport::{DeployOptions, default_trial_id, run_deployed};

    let stall_timeout = crate::seconds_flag("--stall-timeout-s", args.stall_timeout_s)?;
    if stall_timeout.is_zero() {
        bail!("--stall-timeout-s must be a positive number of seconds, got {}", args.stall_timeout_s);
    }
    let router = router_endpoint(args);
    let node_dir = std::env::current_exe()
        .context("locating this executable")?
        .parent()
        .map(Path::to_path_buf)
        .context("locating the node binaries")?;
    let options = DeployOptions {
        router,
        zenoh_config: args.zenoh_config.clone(),
        node_zenoh_config: args.node_zenoh_config.clone(),
        link_lease: args.link_lease_s.map(|s| crate::seconds_flag("--link-lease-s", s)).transpose()?,
        trial: args.trial.clone().unwrap_or_else(|| default_trial_id(config)),
        robot: args.robot.clone(),
        stall_timeout,
        external_nodes: args.external_nodes,
        trial_key: args.trial_key()?,
        node_dir,
    };
    let on_ready = |endpoint: &str| {
        tell!(
            "zenoh: trial keys explore/{}/{}/…, nodes connect to {endpoint} (watch with: explore watch --connect {endpoint} {})",
            options.trial,
            options.robot,
            options.trial
        )
    };
    let outcome =
        run_deployed(&options, config, setup, out, on_ready, on_status).context("--deploy processes")?;
    let r = &outcome.report;
    tell!(
        "deploy: {:.0} ticks/s, {:.0} payload bytes/tick, scan→cmd latency median {:.3} ms, p99 {:.3} ms (ticks without a plan: p99 {:.3} ms); wrote {}",
        r.ticks_per_s,
        r.payload_bytes_per_tick,
        r.scan_to_cmd_latency.median_us / 1e3,
        r.scan_to_cmd_latency.p99_us / 1e3,
        r.scan_to_cmd_latency_no_plan.p99_us / 1e3,
        out.join(explore::transport::DEPLOY_REPORT_FILE).display()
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

#[cfg(feature = "zenoh")]
fn router_endpoint(args: &DeployArgs) -> explore::transport::RouterEndpoint {
    use explore::transport::RouterEndpoint;
    match (&args.connect, &args.listen) {
        (Some(c), _) => RouterEndpoint::Connect(c.clone()),
        (None, Some(l)) => RouterEndpoint::Listen(l.clone()),
        (None, None) => RouterEndpoint::EmbeddedLoopback,
    }
}

/// `--publish`: puts the in-process trial `run` (id `trial`) on the session that --connect,
/// --listen and --zenoh-config describe, sealed with --trial-key-file's key or a fresh one.
#[cfg(feature = "zenoh")]
pub fn publish(run: &mut explore::launch::InProcessRun<'_>, args: &DeployArgs, trial: &str) -> Result<()> {
    use anyhow::Context;
    let key = match args.trial_key()? {
        Some(k) => k,
        None => explore::codec::TrialKey::generate().context("--publish: making a trial key")?,
    };
    let endpoint =
        run.publish(&router_endpoint(args), args.zenoh_config.as_deref(), key).context("--publish")?;
    tell!(
        "zenoh: publishing explore/{trial}/{}/… (watch with: explore watch --connect {endpoint} {trial}; or explore monitor --connect {endpoint})",
        args.robot
    );
    if let Some(s) = args.wait_for_watcher_s {
        let limit = crate::seconds_flag("--wait-for-watcher-s", s)?;
        tell!("zenoh: waiting up to {s} s for a watcher before the first tick");
        if !run.wait_for_watcher(limit) {
            tell!("zenoh: no watcher within {s} s; starting");
        }
    }
    Ok(())
}
