//! `explore watch`: follow a deployed trial from any process or machine on its Zenoh network.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::codec::{self, MapSnapshot};
use explore::geometry::{Pose2, WorldPoint};
use explore::grid::ReflectionGrid;
use explore::mapping::apply_map_update;
use explore::message::{Goal, MapUpdate, PoseEstimate, Tick, TrialState, TrialStatus};
use explore::transport::{Channel, SessionOptions, TrialKeys, open_session};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;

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
}

pub fn watch(args: WatchArgs) -> Result<()> {
    for (flag, v) in [("--timeout-s", args.timeout_s), ("--every-s", args.every_s)] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{flag} must be a non-negative number of seconds, got {v}");
        }
    }
    let options = SessionOptions {
        connect: vec![args.connect.clone()],
        config_file: args.zenoh_config.clone(),
        ..SessionOptions::default()
    };
    options.zenoh_config()?;
    let runtime = explore::transport::zenoh_runtime().context("starting the tokio runtime")?;
    runtime.block_on(async {
        let session = open_session(&options).await?;
        let r = tokio::time::timeout(Duration::from_secs_f64(args.timeout_s), follow(&session, &args)).await;
        let _ = session.close().await;
        match r {
            Ok(r) => r,
            Err(_) => bail!("the trial did not end within --timeout-s {}", args.timeout_s),
        }
    })
}

/// The trial and robot of the first launcher token found.
async fn discover(
    session: &zenoh::Session,
    trial: Option<&str>,
    robot: Option<&str>,
) -> Result<(String, String)> {
    if let Some(t) = trial {
        return Ok((t.to_string(), robot.unwrap_or("robot1").to_string()));
    }
    let pattern = format!("explore/*/{}/node/launcher", robot.unwrap_or("*"));
    let replies = session
        .liveliness()
        .get(pattern.clone())
        .timeout(Duration::from_secs(3))
        .await
        .map_err(|e| anyhow::anyhow!("liveliness query {pattern}: {e}"))?;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            let parts: Vec<&str> = sample.key_expr().as_str().split('/').collect();
            if parts.len() == 5 {
                return Ok((parts[1].to_string(), parts[2].to_string()));
            }
        }
    }
    bail!("no running trial found on this network (no {pattern} token)")
}

/// The slam node's current map, if it answers.
async fn fetch_snapshot(session: &zenoh::Session, keys: &TrialKeys) -> Result<Option<MapSnapshot>> {
    let replies = session
        .get(keys.map())
        .timeout(Duration::from_secs(5))
        .await
        .map_err(|e| anyhow::anyhow!("querying {}: {e}", keys.map()))?;
    let mut snapshot: Option<MapSnapshot> = None;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            match codec::decode::<MapSnapshot>(&sample.payload().to_bytes(), None) {
                Ok((_, s)) => snapshot = Some(s),
                Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e, "rejected map snapshot"),
            }
        }
    }
    Ok(snapshot)
}

async fn follow(session: &zenoh::Session, args: &WatchArgs) -> Result<()> {
    let (trial, robot) = discover(session, args.trial.as_deref(), args.robot.as_deref()).await?;
    let keys = TrialKeys::new(&trial, &robot).map_err(anyhow::Error::msg)?;
    let sub = |ch: Channel| session.declare_subscriber(keys.channel(ch));
    let err = |e: zenoh::Error| anyhow::anyhow!("subscribing under {}: {e}", keys.prefix());
    let status_sub = sub(Channel::Status).await.map_err(err)?;
    let pose_sub = sub(Channel::Pose).await.map_err(err)?;
    let goal_sub = sub(Channel::Goal).await.map_err(err)?;
    let update_sub = sub(Channel::MapUpdate).await.map_err(err)?;
    let launcher_sub = session
        .liveliness()
        .declare_subscriber(keys.node_token("launcher"))
        .history(true)
        .await
        .map_err(err)?;

    // Subscribed first, so no update between the snapshot and the subscription is lost.
    let snapshot = fetch_snapshot(session, &keys).await?;
    let (mut grid, mut applied_through): (Option<ReflectionGrid>, Option<Tick>) = match &snapshot {
        Some(s) => {
            let grid = s.to_grid().context("the map snapshot's counts do not fill its grid")?;
            say!(
                "trial {trial} robot {robot}: map snapshot: tick {}, {} updates, {} observed cells ({} x {} at {} m)",
                s.tick,
                s.updates_applied,
                grid.observed_cells(),
                s.geometry.width,
                s.geometry.height,
                s.geometry.resolution_m
            );
            (Some(grid), (s.updates_applied > 0).then_some(s.tick))
        }
        None => {
            say!(
                "trial {trial} robot {robot}: no map snapshot (is explore-slam up?); following live updates only"
            );
            (None, None)
        }
    };
    let mut run_id = None;
    let mut pose: Option<Pose2> = None;
    let mut goal: Option<WorldPoint> = None;
    let mut live_updates = 0u64;
    let mut rejected = 0u64;
    let mut last_print: Option<Instant> = None;
    let every = Duration::from_secs_f64(args.every_s);
    loop {
        tokio::select! {
            s = status_sub.recv_async() => {
                let Ok(s) = s else { bail!("the Zenoh session closed") };
                let Ok((h, status)) = codec::decode::<TrialStatus>(&s.payload().to_bytes(), run_id) else {
                    rejected += 1;
                    continue;
                };
                run_id.get_or_insert(h.run_id);
                let done = status.state != TrialState::Running;
                if done || last_print.is_none_or(|t| t.elapsed() >= every) {
                    print_line(&status, pose, goal, grid.as_ref(), live_updates);
                    last_print = Some(Instant::now());
                }
                if let TrialState::Finished(t) = status.state {
                    say!(
                        "trial {trial} finished: {} at tick {}; {live_updates} live map updates applied; {rejected} payloads rejected",
                        t.as_str(),
                        status.tick
                    );
                    return Ok(());
                }
            }
            s = pose_sub.recv_async() => {
                let Ok(s) = s else { bail!("the Zenoh session closed") };
                match codec::decode::<PoseEstimate>(&s.payload().to_bytes(), run_id) {
                    Ok((_, p)) => pose = Some(p.pose_in_map),
                    Err(_) => rejected += 1,
                }
            }
            s = goal_sub.recv_async() => {
                let Ok(s) = s else { bail!("the Zenoh session closed") };
                match codec::decode::<Goal>(&s.payload().to_bytes(), run_id) {
                    Ok((_, g)) => goal = Some(g.goal_in_map),
                    Err(_) => rejected += 1,
                }
            }
            s = update_sub.recv_async() => {
                let Ok(s) = s else { bail!("the Zenoh session closed") };
                match codec::decode::<MapUpdate>(&s.payload().to_bytes(), run_id) {
                    Ok((_, u)) => {
                        let fresh = applied_through.is_none_or(|t| u.tick > t);
                        if !u.rebase.is_empty() && fresh && grid.is_some() {
                            // A loop closure moved past insertions, which this replica (started
                            // from a snapshot) does not hold: take a fresh snapshot instead.
                            if let Some(s) = fetch_snapshot(session, &keys).await? {
                                if let Some(g) = s.to_grid() {
                                    say!("map rebased by a loop closure at tick {}: new snapshot of tick {}", u.tick, s.tick);
                                    grid = Some(g);
                                    applied_through = Some(s.tick);
                                }
                            }
                            continue;
                        }
                        if let Some(g) = grid.as_mut().filter(|_| fresh) {
                            apply_map_update(g, &u, |_| {});
                            applied_through = Some(u.tick);
                            live_updates += 1;
                        }
                    }
                    Err(_) => rejected += 1,
                }
            }
            s = launcher_sub.recv_async() => {
                let Ok(s) = s else { bail!("the Zenoh session closed") };
                if s.kind() == SampleKind::Delete {
                    bail!("the launcher of trial {trial} went away before the trial ended");
                }
            }
        }
    }
}

fn print_line(
    s: &TrialStatus,
    pose: Option<Pose2>,
    goal: Option<WorldPoint>,
    grid: Option<&ReflectionGrid>,
    live_updates: u64,
) {
    let pose = pose
        .map_or("-".into(), |p| format!("({:.2}, {:.2}, {:.0}°)", p.x_m, p.y_m, p.theta_rad.to_degrees()));
    let goal = goal.map_or("-".into(), |g| format!("({:.2}, {:.2})", g.x_m, g.y_m));
    let cells = grid.map_or("-".into(), |g| g.observed_cells().to_string());
    say!(
        "tick {:>6}  sim {:>7.1} s  pose {pose}  goal {goal}  path {:.2} m  goals {}  coverage {:.3}  map cells {cells}  live updates {live_updates}",
        s.tick,
        s.sim_time_s,
        s.path_length_m,
        s.goals,
        s.coverage
    );
}
