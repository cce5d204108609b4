//! `explore monitor`: every trial on a Zenoh network, live in Foxglove.

use anyhow::{Context, Result};
use clap::Args;
use explore::transport::{MonitorEvent, MonitorOptions, SessionOptions, run_monitor};
use std::path::PathBuf;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Only these trial ids [default: every trial found, as they start]
    pub trials: Vec<String>,
    /// Zenoh endpoint of the trials' network (a launcher's embedded router, a zenohd, an
    /// experiment supervisor's --listen endpoint, `explore run --publish`'s router)
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub connect: String,
    /// Zenoh configuration file (JSON5); --connect overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Serve Foxglove's WebSocket protocol here (HOST:PORT; port 0: a free port, said at the start)
    #[arg(long, value_name = "ADDR", default_value = explore::recording::DEFAULT_FOXGLOVE_ADDRESS)]
    pub foxglove: String,
    /// Stop after this many seconds of wall time [default: at Ctrl-C or SIGTERM]
    #[arg(long, allow_hyphen_values = true)]
    pub timeout_s: Option<f64>,
    /// Stop once the trials bridged (each named one) have ended
    #[arg(long)]
    pub once: bool,
}

pub fn monitor(args: MonitorArgs) -> Result<()> {
    let timeout = args.timeout_s.map(|s| crate::seconds_flag("--timeout-s", s)).transpose()?;
    let options = MonitorOptions {
        session: SessionOptions {
            connect: vec![args.connect.clone()],
            config_file: args.zenoh_config.clone(),
            ..SessionOptions::default()
        },
        foxglove_address: args.foxglove.clone(),
        trials: args.trials.clone(),
        timeout,
        stop_on_signal: true,
        once: args.once,
    };
    let summary = run_monitor(&options, &CancellationToken::new(), print_event).context("explore monitor")?;
    say!(
        "monitor: {} trials bridged, {} messages sent, {} map snapshots, {} samples rejected, {} dropped",
        summary.trials,
        summary.messages,
        summary.snapshots,
        summary.rejected,
        summary.dropped
    );
    Ok(())
}

fn print_event(event: &MonitorEvent) {
    match event {
        MonitorEvent::Serving { address } => tell!("foxglove: serving ws://{address}"),
        MonitorEvent::Bridged { trial, robot, dt_s } => {
            tell!("trial {trial} robot {robot}: bridged to /explore/{trial}/{robot}/… (ticks {dt_s} s)")
        }
        MonitorEvent::Snapshot { trial, robot, tick } => {
            tell!("trial {trial} robot {robot}: map snapshot of tick {tick}")
        }
        MonitorEvent::Finished { trial, robot, termination, tick } => {
            tell!("trial {trial} robot {robot}: finished, {} at tick {tick}", termination.as_str())
        }
        MonitorEvent::Gone { trial, robot } => tell!("trial {trial} robot {robot}: gone, unadvertised"),
        MonitorEvent::NoSpec { trial, robot, reason } => {
            tell!("trial {trial} robot {robot}: not bridged ({reason})")
        }
    }
}
