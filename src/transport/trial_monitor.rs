//! A monitor of a deployed trial (`explore watch`), from any process or machine on its Zenoh
//! network: it finds the trial by its launcher's liveliness token, replays the live map updates on
//! the slam node's map snapshot and reports the trial's progress as [`WatchEvent`]s until the
//! trial ends, the launcher goes away, the time is up or the caller stops it.

use super::{Channel, SessionOptions, TransportError, TrialKeys, open_session, zenoh_runtime};
use crate::codec::{self, MapSnapshot, TrialKey, Verify};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::ReflectionGrid;
use crate::mapping::apply_map_update;
use crate::message::{Goal, MapUpdate, PoseEstimate, Termination, Tick, TrialState, TrialStatus};
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;
use zenoh::sample::SampleKind;

/// The robot watched when neither the caller nor a discovered launcher names one.
pub const DEFAULT_WATCH_ROBOT: &str = "robot1";
/// How long the monitor looks for a launcher token when no trial is named.
const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(3);
/// How long the monitor waits for the slam node's map snapshot.
const SNAPSHOT_TIMEOUT: Duration = Duration::from_secs(5);

/// What to watch, and how.
#[derive(Debug, Clone)]
pub struct WatchOptions {
    pub session: SessionOptions,
    /// The trial id; `None`: the first trial whose launcher token is found.
    pub trial: Option<String>,
    /// The robot; `None`: [`DEFAULT_WATCH_ROBOT`] of a named trial, else any launcher's.
    pub robot: Option<String>,
    /// Wall time after the session is open until the watch gives up ([`WatchEnd::TimedOut`]).
    pub timeout: Duration,
    /// Least wall time between two [`WatchEvent::Progress`] (zero: every status); the trial's last
    /// status is always reported.
    pub every: Duration,
    /// The trial's key: payloads that do not verify under it are rejected. `None`: they are read
    /// unchecked (a monitor only shows, it never steers the trial).
    pub trial_key: Option<TrialKey>,
}

impl WatchOptions {
    fn verify(&self) -> Verify<'_> {
        self.trial_key.as_ref().map_or(Verify::Unchecked, Verify::Key)
    }
}

/// What the monitor sees, in order: one of `Snapshot` and `NoSnapshot`, then `Progress` and
/// `Rebased` as they come.
#[derive(Debug, Clone, Copy)]
pub enum WatchEvent<'a> {
    /// The slam node's map, taken after the monitor subscribed (so no update in between is lost).
    Snapshot { trial: &'a str, robot: &'a str, snapshot: &'a MapSnapshot, grid: &'a ReflectionGrid },
    /// No map snapshot (no slam node answered): the monitor follows live updates only, no map.
    NoSnapshot { trial: &'a str, robot: &'a str },
    /// A status of the trial with the latest pose and goal seen and the monitor's map.
    Progress {
        status: &'a TrialStatus,
        pose: Option<Pose2>,
        goal: Option<WorldPoint>,
        /// Observed cells of the monitor's map; `None` without a snapshot.
        map_cells: Option<usize>,
        /// Live map updates applied to the snapshot so far.
        live_updates: u64,
    },
    /// A loop closure rebased the map past insertions the monitor's map does not hold: it was
    /// replaced by a new snapshot.
    Rebased { update_tick: Tick, snapshot_tick: Tick },
}

/// How a watch ended, when not by an error.
#[derive(Debug, Clone, PartialEq)]
pub enum WatchEnd {
    /// The trial finished.
    Finished {
        trial: String,
        termination: Termination,
        tick: Tick,
        /// Live map updates applied to the snapshot.
        live_updates: u64,
        /// Payloads that did not decode (or were of another run).
        rejected: u64,
    },
    /// [`WatchOptions::timeout`] passed first.
    TimedOut,
    /// The caller's stop signal came first.
    Stopped,
}

/// Why a watch failed.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("starting the tokio runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Keys(super::InvalidKeySegment),
    #[error("liveliness query {pattern}: {message}")]
    Discovery { pattern: String, message: String },
    #[error("no running trial found on this network (no {pattern} token)")]
    NoTrial { pattern: String },
    #[error("subscribing under {prefix}: {message}")]
    Subscribe { prefix: String, message: String },
    #[error("querying {key}: {message}")]
    Query { key: String, message: String },
    #[error("the map snapshot's counts do not fill its grid")]
    BadSnapshot,
    #[error("the Zenoh session closed")]
    SessionClosed,
    #[error("the launcher of trial {trial} went away before the trial ended")]
    LauncherGone { trial: String },
    #[error(
        "trial {trial} ended, and not one of its {unauthenticated} payloads seen verified under the given trial key: it is not this trial's key"
    )]
    WrongKey { trial: String, unauthenticated: u64 },
}

/// What a watch rejected.
#[derive(Default)]
struct Rejections {
    all: u64,
    unauthenticated: u64,
}

impl Rejections {
    fn count(&mut self, e: &codec::CodecError) {
        self.all += 1;
        if matches!(e, codec::CodecError::Unauthenticated { .. }) {
            self.unauthenticated += 1;
        }
    }
}

/// Watches a deployed trial as `options` say, calling `on_event` with what it sees, until the
/// trial ends, the time is up or `stop` is cancelled. Opens its own session and tokio runtime.
pub fn watch_trial(
    options: &WatchOptions,
    stop: &CancellationToken,
    mut on_event: impl FnMut(WatchEvent<'_>),
) -> Result<WatchEnd, WatchError> {
    options.session.zenoh_config()?;
    let runtime = zenoh_runtime().map_err(WatchError::Runtime)?;
    runtime.block_on(async {
        let session = open_session(&options.session).await?;
        let r = tokio::select! {
            r = tokio::time::timeout(options.timeout, follow(&session, options, &mut on_event)) => {
                r.unwrap_or(Ok(WatchEnd::TimedOut))
            }
            _ = stop.cancelled() => Ok(WatchEnd::Stopped),
        };
        let _ = session.close().await;
        r
    })
}

/// The trial and robot of the first launcher token found.
async fn discover(
    session: &zenoh::Session,
    trial: Option<&str>,
    robot: Option<&str>,
) -> Result<(String, String), WatchError> {
    if let Some(t) = trial {
        return Ok((t.to_string(), robot.unwrap_or(DEFAULT_WATCH_ROBOT).to_string()));
    }
    let pattern = format!("explore/*/{}/node/launcher", robot.unwrap_or("*"));
    let replies = session
        .liveliness()
        .get(pattern.clone())
        .timeout(DISCOVERY_TIMEOUT)
        .await
        .map_err(|e| WatchError::Discovery { pattern: pattern.clone(), message: e.to_string() })?;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            let parts: Vec<&str> = sample.key_expr().as_str().split('/').collect();
            if parts.len() == 5 {
                return Ok((parts[1].to_string(), parts[2].to_string()));
            }
        }
    }
    Err(WatchError::NoTrial { pattern })
}

/// The slam node's current map, if it answers.
async fn fetch_snapshot(
    session: &zenoh::Session,
    keys: &TrialKeys,
    verify: Verify<'_>,
) -> Result<Option<MapSnapshot>, WatchError> {
    let replies = session
        .get(keys.map())
        .timeout(SNAPSHOT_TIMEOUT)
        .await
        .map_err(|e| WatchError::Query { key: keys.map(), message: e.to_string() })?;
    let mut snapshot: Option<MapSnapshot> = None;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            match codec::decode::<MapSnapshot>(&sample.payload().to_bytes(), None, verify) {
                Ok((_, s)) => snapshot = Some(s),
                Err(e) => tracing::warn!(key = %sample.key_expr(), error = %e, "rejected map snapshot"),
            }
        }
    }
    Ok(snapshot)
}

async fn follow(
    session: &zenoh::Session,
    options: &WatchOptions,
    on_event: &mut impl FnMut(WatchEvent<'_>),
) -> Result<WatchEnd, WatchError> {
    let (trial, robot) = discover(session, options.trial.as_deref(), options.robot.as_deref()).await?;
    let keys = TrialKeys::new(&trial, &robot).map_err(WatchError::Keys)?;
    let verify = options.verify();
    let sub = |ch: Channel| session.declare_subscriber(keys.channel(ch));
    let err =
        |e: zenoh::Error| WatchError::Subscribe { prefix: keys.prefix().to_string(), message: e.to_string() };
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
    let snapshot = fetch_snapshot(session, &keys, verify).await?;
    let (mut grid, mut applied_through): (Option<ReflectionGrid>, Option<Tick>) = match &snapshot {
        Some(s) => {
            let grid = s.to_grid().ok_or(WatchError::BadSnapshot)?;
            on_event(WatchEvent::Snapshot { trial: &trial, robot: &robot, snapshot: s, grid: &grid });
            (Some(grid), (s.updates_applied > 0).then_some(s.tick))
        }
        None => {
            on_event(WatchEvent::NoSnapshot { trial: &trial, robot: &robot });
            (None, None)
        }
    };
    let mut run_id = None;
    let mut pose: Option<Pose2> = None;
    let mut goal: Option<WorldPoint> = None;
    let mut live_updates = 0u64;
    let mut rejected = Rejections::default();
    let mut statuses_accepted = 0u64;
    let mut last_progress: Option<Instant> = None;
    loop {
        tokio::select! {
            s = status_sub.recv_async() => {
                let Ok(s) = s else { return Err(WatchError::SessionClosed) };
                let (h, status) = match codec::decode::<TrialStatus>(&s.payload().to_bytes(), run_id, verify) {
                    Ok(decoded) => decoded,
                    Err(e) => {
                        rejected.count(&e);
                        continue;
                    }
                };
                statuses_accepted += 1;
                run_id.get_or_insert(h.run_id);
                let done = status.state != TrialState::Running;
                if done || last_progress.is_none_or(|t| t.elapsed() >= options.every) {
                    let map_cells = grid.as_ref().map(ReflectionGrid::observed_cells);
                    on_event(WatchEvent::Progress { status: &status, pose, goal, map_cells, live_updates });
                    last_progress = Some(Instant::now());
                }
                if let TrialState::Finished(termination) = status.state {
                    let rejected = rejected.all;
                    return Ok(WatchEnd::Finished { trial, termination, tick: status.tick, live_updates, rejected });
                }
            }
            s = pose_sub.recv_async() => {
                let Ok(s) = s else { return Err(WatchError::SessionClosed) };
                match codec::decode::<PoseEstimate>(&s.payload().to_bytes(), run_id, verify) {
                    Ok((_, p)) => pose = Some(p.pose_in_map),
                    Err(e) => rejected.count(&e),
                }
            }
            s = goal_sub.recv_async() => {
                let Ok(s) = s else { return Err(WatchError::SessionClosed) };
                match codec::decode::<Goal>(&s.payload().to_bytes(), run_id, verify) {
                    Ok((_, g)) => goal = Some(g.goal_in_map),
                    Err(e) => rejected.count(&e),
                }
            }
            s = update_sub.recv_async() => {
                let Ok(s) = s else { return Err(WatchError::SessionClosed) };
                match codec::decode::<MapUpdate>(&s.payload().to_bytes(), run_id, verify) {
                    Ok((_, u)) => {
                        let fresh = applied_through.is_none_or(|t| u.tick > t);
                        if !u.rebase.is_empty() && fresh && grid.is_some() {
                            // A loop closure moved past insertions, which this replica (started
                            // from a snapshot) does not hold: take a fresh snapshot instead.
                            if let Some(s) = fetch_snapshot(session, &keys, verify).await?
                                && let Some(g) = s.to_grid()
                            {
                                on_event(WatchEvent::Rebased { update_tick: u.tick, snapshot_tick: s.tick });
                                grid = Some(g);
                                applied_through = Some(s.tick);
                            }
                            continue;
                        }
                        if let Some(g) = grid.as_mut().filter(|_| fresh) {
                            apply_map_update(g, &u, |_| {});
                            applied_through = Some(u.tick);
                            live_updates += 1;
                        }
                    }
                    Err(e) => rejected.count(&e),
                }
            }
            s = launcher_sub.recv_async() => {
                let Ok(s) = s else { return Err(WatchError::SessionClosed) };
                if s.kind() == SampleKind::Delete {
                    if statuses_accepted == 0 && rejected.unauthenticated > 0 {
                        return Err(WatchError::WrongKey { trial, unauthenticated: rejected.unauthenticated });
                    }
                    return Err(WatchError::LauncherGone { trial });
                }
            }
        }
    }
}
