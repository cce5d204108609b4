//! `explore watch`: follow a deployed trial from any process or machine on its Zenoh network.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::transport::{SessionOptions, WatchEnd, WatchEvent, WatchOptions, watch_trial};
use std::path::PathBuf;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct WatchArgs {
    /// Trial id [default: the first trial whose launcher is up]
    pub trial: Option<String>,
    /// Robot name [default: robot1, or the discovered trial's]
    #[arg(long)]
    pub robot: Option<String>,
    /// Zenoh endpoint of the trial's network (the launcher's embedded router or a zenohd)
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub connect: String,
    /// Zenoh configuration file (JSON5); --connect overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Give up after this many seconds of wall time
    #[arg(long, default_value_t = 3600.0)]
    pub timeout_s: f64,
    /// Seconds between progress lines (0: every tick)
    #[arg(long, default_value_t = 0.5)]
    pub every_s: f64,
    /// The trial's key: payloads that do not verify under it are rejected [default: read
    /// unchecked; a watch only shows, it never steers the trial]
    #[arg(long)]
    pub trial_key_file: Option<PathBuf>,
}

pub fn watch(args: WatchArgs) -> Result<()> {
    for (flag, v) in [("--timeout-s", args.timeout_s), ("--every-s", args.every_s)] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{flag} must be a non-negative number of seconds, got {v}");
        }
    }
    let options = WatchOptions {
        session: SessionOptions {
            connect: vec![args.connect.clone()],
            config_file: args.zenoh_config.clone(),
            ..SessionOptions::default()
        },
        trial: args.trial.clone(),
        robot: args.robot.clone(),
        timeout: crate::seconds_flag("--timeout-s", args.timeout_s)?,
        every: crate::seconds_flag("--every-s", args.every_s)?,
        trial_key: args
            .trial_key_file
            .as_deref()
            .map(explore::codec::TrialKey::read_file)
            .transpose()
            .context("--trial-key-file")?,
    };
    match watch_trial(&options, &CancellationToken::new(), print_event)? {
        WatchEnd::Finished { trial, termination, tick, live_updates, rejected } => say!(
            "trial {trial} finished: {} at tick {tick}; {live_updates} live map updates applied; {rejected} payloads rejected",
            termination.as_str()
        ),
        WatchEnd::TimedOut => bail!("the trial did not end within --timeout-s {}", args.timeout_s),
        WatchEnd::Stopped => {}
    }
    Ok(())
}

fn print_event(event: WatchEvent<'_>) {
    match event {
        WatchEvent::Snapshot { trial, robot, snapshot: s, grid } => say!(
            "trial {trial} robot {robot}: map snapshot: tick {}, {} updates, {} observed cells ({} x {} at {} m)",
            s.tick,
            s.updates_applied,
            grid.observed_cells(),
            s.geometry.width,
            s.geometry.height,
            s.geometry.resolution_m
        ),
        WatchEvent::NoSnapshot { trial, robot } => say!(
            "trial {trial} robot {robot}: no map snapshot (is explore-slam up?); following live updates only"
        ),
        WatchEvent::Rebased { update_tick, snapshot_tick } => {
            say!("map rebased by a loop closure at tick {update_tick}: new snapshot of tick {snapshot_tick}")
        }
        WatchEvent::Progress { status: s, pose, goal, map_cells, live_updates } => {
            let pose = pose.map_or("-".into(), |p| {
                format!("({:.2}, {:.2}, {:.0}°)", p.x_m, p.y_m, p.theta_rad.to_degrees())
            });
            let goal = goal.map_or("-".into(), |g| format!("({:.2}, {:.2})", g.x_m, g.y_m));
            let cells = map_cells.map_or("-".into(), |c| c.to_string());
            say!(
                "tick {:>6}  sim {:>7.1} s  pose {pose}  goal {goal}  path {:.2} m  goals {}  coverage {:.3}  map cells {cells}  live updates {live_updates}",
                s.tick,
                s.sim_time_s,
                s.path_length_m,
                s.goals,
                s.coverage
            );
        }
    }
}
