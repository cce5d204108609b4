//! [`replay`]: a recorded trial's SLAM and explorer run again from the recorded scans, odometry
//! and true poses, and what they compute compared with what was recorded, tick by tick.
//!
//! The sensor and the drive are not re-run: their outputs are the replay's inputs (the drive's
//! commands enter the run digest as recorded). The localization and the explorer are built
//! from the recording's trial configuration exactly as every runtime builds them
//! ([`TrialConfig::localization_node`], [`TrialConfig::explorer_node`]), so a recording of a
//! deterministic trial replays bit for bit: the same pose estimates, map updates and explorer
//! ticks and decisions, the same `run_digest` and `trajectory_sha256` as the trial's `summary.json`.

use super::mcap_recorder::{RAW_MESSAGE_ENCODING, RECORDED_RUN_ID, RESULT_METADATA, TRIAL_METADATA};
use crate::codec::{self, CodecError, ExplorerTick, WireMessage, bincode_config};
use crate::config::TrialConfig;
use crate::evaluation::{TrajectoryRecorder, TrajectoryRow};
use crate::grid::GridGeometry;
use crate::message::{Decision, MapUpdate, Odometry, PoseEstimate, Scan, Tick, TruePose, VelocityCommand};
use crate::runtime::RunDigest;
use crate::trial_keys::{Channel, TrialKeys};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a recording could not be replayed. A recording that replays but computes something else
/// is not an error: see [`ReplayReport::first_mismatch`].
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a complete MCAP file (truncated, or not MCAP): {source}")]
    NotMcap { path: PathBuf, source: mcap::McapError },
    #[error("{path}: no `{TRIAL_METADATA}` metadata: not a recording of `explore run --record`")]
    NoTrialMetadata { path: PathBuf },
    #[error("{path}: the `{TRIAL_METADATA}` metadata's `{field}` is missing or unreadable: {detail}")]
    BadTrialMetadata { path: PathBuf, field: &'static str, detail: String },
    #[error("{path}: message {sequence} on {topic}: {source}")]
    BadMessage { path: PathBuf, topic: String, sequence: u32, source: CodecError },
    #[error("{path}: message {sequence} on {topic} is for tick {found}, after tick {current}: out of order")]
    OutOfOrder { path: PathBuf, topic: String, sequence: u32, found: Tick, current: Tick },
    #[error("{path}: tick {tick} has no {channel} message")]
    MissingMessage { path: PathBuf, tick: Tick, channel: &'static str },
    #[error("{path}: a directory with {found} .mcap files and no trial.mcap: name the recording")]
    NoRecordingIn { path: PathBuf, found: usize },
    #[error("{path}: no tick recorded")]
    Empty { path: PathBuf },
}

/// A recomputed message that differs from the recorded one.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Mismatch {
    pub tick: Tick,
    /// The channel, as its key suffix: `pose`, `map/update`, `explorer` or `decision`.
    pub channel: &'static str,
}

/// What a replay computed and how it compares with the recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    pub trial: String,
    pub robot: String,
    pub ticks: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// The replay's own digest and trajectory sha.
    pub run_digest: String,
    pub trajectory_sha256: String,
    /// The trial's, from the recording's `explore.result` metadata; none in a recording whose
    /// trial did not finish.
    pub recorded_run_digest: Option<String>,
    pub recorded_trajectory_sha256: Option<String>,
    /// Ticks with at least one recomputed message unlike the recorded one.
    pub mismatched_ticks: u64,
    pub first_mismatch: Option<Mismatch>,
}

impl ReplayReport {
    /// Sim seconds replayed per wall second.
    pub fn real_time_factor(&self) -> f64 {
        self.sim_time_s / self.wall_time_s.max(1e-9)
    }

    /// Whether everything recomputed equals the recording: no message differs, and the digest
    /// and trajectory sha equal the recorded trial's (where the recording has them).
    pub fn is_identical(&self) -> bool {
        self.first_mismatch.is_none()
            && self.recorded_run_digest.as_ref().is_none_or(|d| *d == self.run_digest)
            && self.recorded_trajectory_sha256.as_ref().is_none_or(|d| *d == self.trajectory_sha256)
    }
}

/// One tick's recorded messages.
#[derive(Default)]
struct RecordedTick {
    truth: Option<TruePose>,
    odometry: Option<Odometry>,
    scan: Option<Scan>,
    estimate: Option<PoseEstimate>,
    map_update: Option<MapUpdate>,
    explorer: Option<ExplorerTick>,
    command: Option<VelocityCommand>,
    decision: Option<Decision>,
}

/// The recording's trial: configuration, map geometry, keys, and its outcome if it has one.
pub(super) struct RecordedTrial {
    pub(super) config: TrialConfig,
    map_geometry: GridGeometry,
    pub(super) keys: TrialKeys,
    result: Option<BTreeMap<String, String>>,
}

/// The recording's trial, from its metadata.
pub(super) fn read_trial(path: &Path, bytes: &[u8]) -> Result<RecordedTrial, ReplayError> {
    let not_mcap = |source| ReplayError::NotMcap { path: path.to_path_buf(), source };
    let summary = mcap::Summary::read(bytes).map_err(not_mcap)?;
    let no_trial = || ReplayError::NoTrialMetadata { path: path.to_path_buf() };
    let summary = summary.ok_or_else(no_trial)?;
    let mut trial = None;
    let mut result = None;
    for index in &summary.metadata_indexes {
        if index.name == TRIAL_METADATA || index.name == RESULT_METADATA {
            let record = mcap::read::metadata(bytes, index).map_err(not_mcap)?;
            if index.name == TRIAL_METADATA {
                trial = Some(record.metadata)
            } else {
                result = Some(record.metadata)
            }
        }
    }
    let trial = trial.ok_or_else(no_trial)?;
    let bad =
        |field, detail: String| ReplayError::BadTrialMetadata { path: path.to_path_buf(), field, detail };
    let field = |name: &'static str| trial.get(name).ok_or_else(|| bad(name, "missing".into()));
    let config: TrialConfig =
        serde_json::from_str(field("config")?).map_err(|e| bad("config", e.to_string()))?;
    let map_geometry: GridGeometry =
        serde_json::from_str(field("map_geometry")?).map_err(|e| bad("map_geometry", e.to_string()))?;
    let keys = TrialKeys::new(field("trial")?, field("robot")?).map_err(|e| bad("trial", e.to_string()))?;
    Ok(RecordedTrial { config, map_geometry, keys, result })
}

/// Exact comparison: the messages' bodies in the wire layout (bit for bit, NaNs included).
fn same<T: Serialize>(a: &T, b: &T) -> bool {
    let bytes = |m: &T| bincode::serde::encode_to_vec(m, bincode_config()).ok();
    bytes(a).is_some_and(|x| Some(x) == bytes(b))
}

/// The trial's localization and explorer, re-run tick by tick.
struct Rerun {
    localization: crate::nodes::LocalizationNode,
    explorer: crate::nodes::ExplorerNode,
    digest: RunDigest,
    trajectory: TrajectoryRecorder,
    ticks: u64,
    last_tick: Tick,
    mismatched_ticks: u64,
    first_mismatch: Option<Mismatch>,
}

impl Rerun {
    fn step(&mut self, path: &Path, tick: Tick, r: RecordedTick) -> Result<(), ReplayError> {
        let missing = |channel| ReplayError::MissingMessage { path: path.to_path_buf(), tick, channel };
        let truth = r.truth.ok_or_else(|| missing("truth"))?;
        let odometry = r.odometry.ok_or_else(|| missing("odom"))?;
        let scan = r.scan.ok_or_else(|| missing("scan"))?;
        let loc = self.localization.step(&scan, &odometry, &truth);
        let out = self.explorer.step(&loc.estimate, &loc.map_update);
        let explorer = ExplorerTick { status: out.status, goal: out.goal, path: out.path };
        let differs = [
            ("pose", r.estimate.as_ref().is_none_or(|e| !same(e, &loc.estimate))),
            ("map/update", r.map_update.as_ref().is_none_or(|m| !same(m, &loc.map_update))),
            ("explorer", r.explorer.as_ref().is_none_or(|x| !same(x, &explorer))),
            ("decision", !same(&r.decision, &out.decision)),
        ];
        if let Some((channel, _)) = differs.iter().find(|(_, d)| *d) {
            self.mismatched_ticks += 1;
            self.first_mismatch.get_or_insert(Mismatch { tick, channel });
        }
        self.digest.add_tick(
            &loc.estimate,
            &loc.map_update,
            &explorer.status,
            explorer.goal.as_ref(),
            explorer.path.as_ref(),
        );
        if let Some(command) = &r.command {
            self.digest.add_command(command);
        }
        self.trajectory.push(TrajectoryRow {
            tick,
            true_pose_in_world: truth.true_pose_in_world,
            pose_in_map: loc.estimate.pose_in_map,
        });
        self.ticks += 1;
        self.last_tick = tick;
        Ok(())
    }
}

fn decode_into<M: WireMessage>(slot: &mut Option<M>, data: &[u8]) -> Result<Tick, CodecError> {
    let (header, message) = codec::decode::<M>(data, Some(RECORDED_RUN_ID), codec::Verify::Unchecked)?;
    slot.get_or_insert(message);
    Ok(header.tick)
}

/// Replays the recording at `path` (see the module docs). Reads the whole file into memory.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    let wall = Instant::now();
    let bytes = std::fs::read(path).map_err(|source| ReplayError::Io { path: path.to_path_buf(), source })?;
    let trial = read_trial(path, &bytes)?;
    // The chain's channels (a recording has no `goal`: the explorer tick holds the goal) and the
    // explorer's decisions.
    let channels: BTreeMap<String, Channel> =
        Channel::CHAIN.into_iter().chain([Channel::Decision]).map(|c| (trial.keys.channel(c), c)).collect();
    let mut rerun = Rerun {
        localization: trial.config.localization_node(trial.map_geometry),
        explorer: trial.config.explorer_node(trial.map_geometry),
        digest: RunDigest::default(),
        trajectory: TrajectoryRecorder::default(),
        ticks: 0,
        last_tick: 0,
        mismatched_ticks: 0,
        first_mismatch: None,
    };
    let not_mcap = |source| ReplayError::NotMcap { path: path.to_path_buf(), source };
    let mut current: Option<(Tick, RecordedTick)> = None;
    for message in mcap::MessageStream::new(&bytes).map_err(not_mcap)? {
        let message = message.map_err(not_mcap)?;
        if message.channel.message_encoding != RAW_MESSAGE_ENCODING {
            continue;
        }
        let Some(&channel) = channels.get(&message.channel.topic) else { continue };
        let topic = || message.channel.topic.clone();
        let header = codec::Header::parse(&message.data).map_err(|source| ReplayError::BadMessage {
            path: path.to_path_buf(),
            topic: topic(),
            sequence: message.sequence,
            source,
        })?;
        match &current {
            Some((tick, _)) if header.tick < *tick => {
                return Err(ReplayError::OutOfOrder {
                    path: path.to_path_buf(),
                    topic: topic(),
                    sequence: message.sequence,
                    found: header.tick,
                    current: *tick,
                });
            }
            Some((tick, _)) if header.tick > *tick => {
                if let Some((tick, recorded)) = current.take() {
                    rerun.step(path, tick, recorded)?;
                }
            }
            _ => {}
        }
        let (_, slot) = current.get_or_insert_with(|| (header.tick, RecordedTick::default()));
        let data = &message.data[..];
        let decoded = match channel {
            Channel::Truth => decode_into(&mut slot.truth, data),
            Channel::Odometry => decode_into(&mut slot.odometry, data),
            Channel::Scan => decode_into(&mut slot.scan, data),
            Channel::Pose => decode_into(&mut slot.estimate, data),
            Channel::MapUpdate => decode_into(&mut slot.map_update, data),
            Channel::Explorer => decode_into(&mut slot.explorer, data),
            Channel::Cmd => decode_into(&mut slot.command, data),
            Channel::Decision => decode_into(&mut slot.decision, data),
            _ => Ok(header.tick),
        };
        decoded.map_err(|source| ReplayError::BadMessage {
            path: path.to_path_buf(),
            topic: topic(),
            sequence: message.sequence,
            source,
        })?;
    }
    match current.take() {
        Some((tick, recorded)) => rerun.step(path, tick, recorded)?,
        None => return Err(ReplayError::Empty { path: path.to_path_buf() }),
    }
    let result = trial.result.as_ref();
    let recorded = |key: &str| result.and_then(|r| r.get(key)).filter(|v| !v.is_empty()).cloned();
    Ok(ReplayReport {
        trial: trial.keys.trial.clone(),
        robot: trial.keys.robot.clone(),
        ticks: rerun.ticks,
        sim_time_s: rerun.last_tick as f64 * trial.config.dt_s,
        wall_time_s: wall.elapsed().as_secs_f64(),
        run_digest: rerun.digest.hex(),
        trajectory_sha256: rerun.trajectory.sha256_hex(),
        recorded_run_digest: recorded("run_digest"),
        recorded_trajectory_sha256: recorded("trajectory_sha256"),
        mismatched_ticks: rerun.mismatched_ticks,
        first_mismatch: rerun.first_mismatch,
    })
}
