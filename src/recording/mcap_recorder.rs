//! [`McapRecorder`]: an in-process trial written to an MCAP file as it runs.

use super::foxglove_json::{
    FrameTransform, FrameTransforms, Grid, LaserScan, PackedElementField, Pose, PoseInFrame, Quaternion,
    Time, Vector2, Vector3, base64_bytes, schema,
};
use crate::codec::{self, ExplorerTick, SCHEMA_VERSION, TrialSpec, WireMessage};
use crate::config::TrialConfig;
use crate::experiment::PROGRAM_VERSION;
use crate::geometry::Pose2;
use crate::grid::ReflectionGrid;
use crate::message::Tick;
use crate::message::TrialStatus;
use crate::runtime::{TickMessages, TickObserver, TrialResult, TrialSetup, TrialSummary, run_trial_observed};
use crate::trial_keys::{Channel, DEFAULT_ROBOT, InvalidKeySegment, TrialKeys};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The message encoding of the raw protocol channels: the payloads of the Zenoh deployment,
/// header and bincode body as `PROTOCOL.md` describes them.
pub const RAW_MESSAGE_ENCODING: &str = "x-explore-codec";
/// Sim-time period of the `map` channel's grids (and the last tick's).
pub const MAP_PERIOD_S: f64 = 5.0;
/// The name of the metadata record that holds the trial's spec.
pub const TRIAL_METADATA: &str = "explore.trial";
/// The name of the metadata record that holds the trial's outcome ([`McapRecorder::record_result`]).
pub const RESULT_METADATA: &str = "explore.result";
/// The run id stamped into the raw payloads of an in-process recording (no other run shares the
/// file, so any fixed id would do).
pub const RECORDED_RUN_ID: u64 = 0;

/// Why a recording could not be written; the trial itself is not affected.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: MCAP: {source}")]
    Mcap { path: PathBuf, source: mcap::McapError },
    #[error("encoding a {kind} message: {source}")]
    Codec { kind: &'static str, source: codec::CodecError },
    #[error("{path}: {source}")]
    Keys { path: PathBuf, source: InvalidKeySegment },
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    pub path: PathBuf,
    pub messages: u64,
    pub bytes: u64,
    /// Messages per topic.
    pub per_topic: BTreeMap<String, u64>,
}

/// The channels of a recording, by what they carry.
struct Channels {
    scan: u16,
    pose: u16,
    truth: u16,
    tf: u16,
    map: u16,
    decision: u16,
    raw: BTreeMap<Channel, u16>,
    raw_spec: u16,
}

/// Writes each tick of an in-process trial to an MCAP file (zstd chunks): Foxglove's schemas for
/// the view, and the raw protocol messages a replay needs. The file is written beside `path`
/// and renamed onto it by [`Self::finish`], so a failed recording never leaves a half file where
/// an earlier recording was. The first error stops the recording and is returned by `finish`.
pub struct McapRecorder {
    path: PathBuf,
    partial: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: Channels,
    keys: TrialKeys,
    dt_s: f64,
    map_every_ticks: Tick,
    sequence: u32,
    per_topic: BTreeMap<u16, u64>,
    topics: BTreeMap<u16, String>,
    error: Option<RecordingError>,
}

impl McapRecorder {
    /// Starts a recording of the trial `trial` (robot `robot`) at `path`, with the trial's spec
    /// as metadata and as the first raw message.
    pub fn create(
        path: &Path,
        trial: &str,
        robot: &str,
        setup: &TrialSetup,
        config: &TrialConfig,
    ) -> Result<Self, RecordingError> {
        let (start, world) = (setup.start, &setup.world);
        let keys = TrialKeys::new(trial, robot)
            .map_err(|source| RecordingError::Keys { path: path.to_path_buf(), source })?;
        let name = path.file_name().map_or_else(|| "recording".into(), |n| n.to_string_lossy().into_owned());
        let partial = path.with_file_name(format!(".{name}.partial"));
        let io = |source| RecordingError::Io { path: partial.clone(), source };
        let file = File::create(&partial).map_err(io)?;
        let mcap_err = |source| RecordingError::Mcap { path: partial.clone(), source };
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // One thread: trials run side by side and the bytes must not depend on the host.
            .compression_threads(0)
            .profile("")
            .library(PROGRAM_VERSION);
        let mut writer = options.create(BufWriter::new(file)).map_err(mcap_err)?;
        let view = format!("/{}", keys.prefix());
        let json_channel = |writer: &mut mcap::Writer<_>, topic: String, schema_name: &str| {
            // Our own JSON messages (the decision) are described by the raw channel's layout
            // (PROTOCOL.md); their JSON schema only says they are objects.
            let text =
                schema(schema_name).map_or_else(|| r#"{"type":"object"}"#.to_string(), |s| s.to_string());
            let id = writer.add_schema(schema_name, "jsonschema", text.as_bytes())?;
            writer.add_channel(id, &topic, "json", &BTreeMap::new())
        };
        let scan =
            json_channel(&mut writer, format!("{view}/scan"), "foxglove.LaserScan").map_err(mcap_err)?;
        let pose =
            json_channel(&mut writer, format!("{view}/pose"), "foxglove.PoseInFrame").map_err(mcap_err)?;
        let truth =
            json_channel(&mut writer, format!("{view}/truth"), "foxglove.PoseInFrame").map_err(mcap_err)?;
        let tf = json_channel(&mut writer, "/tf".into(), "foxglove.FrameTransforms").map_err(mcap_err)?;
        let map = json_channel(&mut writer, format!("{view}/map"), "foxglove.Grid").map_err(mcap_err)?;
        let decision =
            json_channel(&mut writer, format!("{view}/decision"), "explore.Decision").map_err(mcap_err)?;
        let version = BTreeMap::from([("schema_version".to_string(), SCHEMA_VERSION.to_string())]);
        let raw_channel = |writer: &mut mcap::Writer<_>, topic: String, kind: &str| {
            let id = writer.add_schema(&format!("explore.{kind}"), "", &[])?;
            writer.add_channel(id, &topic, RAW_MESSAGE_ENCODING, &version)
        };
        let raw_spec = raw_channel(&mut writer, keys.config(), TrialSpec::KIND.as_str()).map_err(mcap_err)?;
        let mut raw = BTreeMap::new();
        for (channel, kind) in raw_kinds() {
            raw.insert(channel, raw_channel(&mut writer, keys.channel(channel), kind).map_err(mcap_err)?);
        }
        let spec = TrialSpec::new(RECORDED_RUN_ID, trial, robot, start, config);
        let map_geometry = config.map_geometry(world);
        writer
            .write_metadata(&mcap::records::Metadata {
                name: TRIAL_METADATA.into(),
                metadata: BTreeMap::from([
                    ("program_version".into(), PROGRAM_VERSION.into()),
                    ("schema_version".into(), SCHEMA_VERSION.to_string()),
                    ("trial".into(), trial.into()),
                    ("robot".into(), robot.into()),
                    (
                        "start_pose_in_world".into(),
                        format!("{},{},{}", start.x_m, start.y_m, start.theta_rad),
                    ),
                    ("config".into(), spec.config_json.clone()),
                    ("map_geometry".into(), serde_json::to_string(&map_geometry).unwrap_or_default()),
                ]),
            })
            .map_err(mcap_err)?;
        let mut topics = BTreeMap::new();
        for (id, topic) in [
            (scan, format!("{view}/scan")),
            (pose, format!("{view}/pose")),
            (truth, format!("{view}/truth")),
            (tf, "/tf".to_string()),
            (map, format!("{view}/map")),
            (decision, format!("{view}/decision")),
            (raw_spec, keys.config()),
        ]
        .into_iter()
        .chain(raw.iter().map(|(c, id)| (*id, keys.channel(*c))))
        {
            topics.insert(id, topic);
        }
        let map_every_ticks = ((MAP_PERIOD_S / config.dt_s).round() as Tick).max(1);
        let mut recorder = Self {
            path: path.to_path_buf(),
            partial,
            writer: Some(writer),
            channels: Channels { scan, pose, truth, tf, map, decision, raw, raw_spec },
            keys,
            dt_s: config.dt_s,
            map_every_ticks,
            sequence: 0,
            per_topic: BTreeMap::new(),
            topics,
            error: None,
        };
        recorder.write_raw(recorder.channels.raw_spec, 0, &spec);
        match recorder.error.take() {
            Some(e) => Err(e),
            None => Ok(recorder),
        }
    }

    /// The topic names of the Foxglove view, under `/explore/<trial>/<robot>/`.
    pub fn view_prefix(&self) -> String {
        format!("/{}", self.keys.prefix())
    }

    fn time_ns(&self, tick: Tick) -> u64 {
        (tick as f64 * self.dt_s * 1e9).round() as u64
    }

    fn write(&mut self, channel_id: u16, tick: Tick, data: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let time = self.time_ns(tick);
        let Some(writer) = self.writer.as_mut() else { return };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        match writer.write_to_known_channel(&header, data) {
            Ok(()) => *self.per_topic.entry(channel_id).or_default() += 1,
            Err(source) => self.error = Some(RecordingError::Mcap { path: self.partial.clone(), source }),
        }
    }

    fn write_json(&mut self, channel_id: u16, tick: Tick, message: &impl serde::Serialize) {
        match serde_json::to_vec(message) {
            Ok(bytes) => self.write(channel_id, tick, &bytes),
            Err(e) => {
                self.error.get_or_insert(RecordingError::Io { path: self.partial.clone(), source: e.into() });
            }
        }
    }

    fn write_raw<M: WireMessage>(&mut self, channel_id: u16, tick: Tick, message: &M) {
        // Stamped with sim time, not the wall clock, so that a recording is a function of the
        // trial alone.
        let header = codec::Header {
            schema_version: SCHEMA_VERSION,
            kind: M::KIND,
            run_id: RECORDED_RUN_ID,
            tick: message.wire_tick(),
            sent_unix_ns: self.time_ns(tick),
        };
        match codec::encode_with_header(message, header) {
            Ok(bytes) => self.write(channel_id, tick, &bytes),
            Err(source) => {
                self.error.get_or_insert(RecordingError::Codec { kind: M::KIND.as_str(), source });
            }
        }
    }

    fn raw_id(&self, channel: Channel) -> u16 {
        self.channels.raw[&channel]
    }

    fn write_map(&mut self, tick: Tick, grid: &ReflectionGrid) {
        let Some((x0, y0, x1, y1)) = grid.observed_bounds() else { return };
        let g = *grid.geometry();
        let (columns, rows) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut data = Vec::with_capacity(columns * rows * 4);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let flat = y * g.width as usize + x;
                if grid.is_unknown(flat) {
                    data.extend_from_slice(&[0, 0, 0, 0]);
                } else {
                    let grey = (255.0 * (1.0 - grid.probability(flat))).round().clamp(0.0, 255.0) as u8;
                    data.extend_from_slice(&[grey, grey, grey, 255]);
                }
            }
        }
        let corner = Pose2::new(
            g.origin.x_m + x0 as f64 * g.resolution_m,
            g.origin.y_m + y0 as f64 * g.resolution_m,
            0.0,
        );
        let field = |name, offset| PackedElementField { name, offset, numeric_type: "UINT8" };
        let message = Grid {
            timestamp: Time::from_ns(self.time_ns(tick)),
            frame_id: "map",
            pose: Pose::planar(corner),
            column_count: columns as u32,
            cell_size: Vector2 { x: g.resolution_m, y: g.resolution_m },
            row_stride: (columns * 4) as u32,
            cell_stride: 4,
            fields: vec![field("red", 0), field("green", 1), field("blue", 2), field("alpha", 3)],
            data: base64_bytes(&data),
        };
        self.write_json(self.channels.map, tick, &message);
    }

    /// Writes the trial's outcome as the metadata record [`RESULT_METADATA`]: its
    /// `trajectory_sha256`, `run_digest`, ticks and termination, which `explore replay` checks.
    pub fn record_result(&mut self, summary: &TrialSummary) {
        if self.error.is_some() {
            return;
        }
        let Some(writer) = self.writer.as_mut() else { return };
        let metadata = mcap::records::Metadata {
            name: RESULT_METADATA.into(),
            metadata: BTreeMap::from([
                ("trajectory_sha256".into(), summary.trajectory_sha256.clone()),
                ("run_digest".into(), summary.run_digest.clone()),
                ("ticks".into(), summary.ticks.to_string()),
                ("termination".into(), summary.termination.to_string()),
            ]),
        };
        if let Err(source) = writer.write_metadata(&metadata) {
            self.error = Some(RecordingError::Mcap { path: self.partial.clone(), source });
        }
    }

    /// Ends the recording: writes the summary, renames the file onto its path, and says what it
    /// holds; or the first error met, with the partial file removed.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordingError> {
        let writer = self.writer.take();
        let result = match (self.error.take(), writer) {
            (Some(e), _) => Err(e),
            (None, None) => Ok(()),
            (None, Some(mut w)) => w
                .finish()
                .map(|_| ())
                .map_err(|source| RecordingError::Mcap { path: self.partial.clone(), source }),
        };
        if let Err(e) = result {
            let _ = std::fs::remove_file(&self.partial);
            return Err(e);
        }
        std::fs::rename(&self.partial, &self.path)
            .map_err(|source| RecordingError::Io { path: self.path.clone(), source })?;
        let bytes = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        let per_topic: BTreeMap<String, u64> =
            self.per_topic.iter().map(|(id, n)| (self.topics[id].clone(), *n)).collect();
        Ok(RecordingSummary { path: self.path.clone(), messages: per_topic.values().sum(), bytes, per_topic })
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // Not finished (a panic, an early return): leave no partial file behind.
        if self.writer.is_some() {
            self.writer = None;
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// The raw protocol channels a recording keeps, and their message kinds.
fn raw_kinds() -> [(Channel, &'static str); 8] {
    [
        (Channel::Truth, crate::message::TruePose::KIND.as_str()),
        (Channel::Odometry, crate::message::Odometry::KIND.as_str()),
        (Channel::Scan, crate::message::Scan::KIND.as_str()),
        (Channel::Pose, crate::message::PoseEstimate::KIND.as_str()),
        (Channel::MapUpdate, crate::message::MapUpdate::KIND.as_str()),
        (Channel::Explorer, ExplorerTick::KIND.as_str()),
        (Channel::Cmd, crate::message::VelocityCommand::KIND.as_str()),
        (Channel::Decision, crate::message::Decision::KIND.as_str()),
    ]
}

/// Runs an in-process trial and records it to `path` (see [`McapRecorder`]), as trial `trial` of
/// robot [`DEFAULT_ROBOT`]; `on_status` sees the status after every tick. The trial runs to its
/// end whatever happens to the recording, and its result is returned either way.
pub fn run_recorded_trial(
    config: &TrialConfig,
    setup: &TrialSetup,
    path: &Path,
    trial: &str,
    mut on_status: impl FnMut(&TrialStatus),
) -> Result<(TrialResult, Result<RecordingSummary, RecordingError>), RecordingError> {
    let mut recorder = McapRecorder::create(path, trial, DEFAULT_ROBOT, setup, config)?;
    let result = run_trial_observed(config, setup, &mut |t: &TickMessages<'_>| {
        on_status(t.status);
        recorder.on_tick(t);
    });
    recorder.record_result(&result.summary);
    Ok((result, recorder.finish()))
}

impl TickObserver for McapRecorder {
    fn on_tick(&mut self, t: &TickMessages<'_>) {
        if self.error.is_some() {
            return;
        }
        let tick = t.true_pose.tick;
        let stamp = Time::from_ns(self.time_ns(tick));
        // Raw protocol messages, in the order they flowed.
        self.write_raw(self.raw_id(Channel::Truth), tick, t.true_pose);
        self.write_raw(self.raw_id(Channel::Odometry), tick, t.odometry);
        self.write_raw(self.raw_id(Channel::Scan), tick, t.scan);
        self.write_raw(self.raw_id(Channel::Pose), tick, &t.localization.estimate);
        self.write_raw(self.raw_id(Channel::MapUpdate), tick, &t.localization.map_update);
        let explorer =
            ExplorerTick { status: t.explorer.status, goal: t.explorer.goal, path: t.explorer.path.clone() };
        self.write_raw(self.raw_id(Channel::Explorer), tick, &explorer);
        if let Some(command) = t.command {
            self.write_raw(self.raw_id(Channel::Cmd), tick, command);
        }
        if let Some(decision) = &t.explorer.decision {
            self.write_raw(self.raw_id(Channel::Decision), tick, decision);
            self.write_json(self.channels.decision, tick, decision);
        }
        // The view.
        let s = t.scan;
        let ranges = s.ranges_m.iter().map(|r| if r.is_finite() { f64::from(*r) } else { 0.0 }).collect();
        let end_angle = s.angle_min_rad + s.angle_increment_rad * (s.ranges_m.len().max(1) - 1) as f64;
        let scan = LaserScan {
            timestamp: stamp,
            frame_id: "base_link",
            pose: Pose::planar(Pose2::default()),
            start_angle: s.angle_min_rad,
            end_angle,
            ranges,
            intensities: Vec::new(),
        };
        self.write_json(self.channels.scan, tick, &scan);
        let estimate = t.localization.estimate.pose_in_map;
        let truth = t.true_pose.true_pose_in_world;
        let pose = PoseInFrame { timestamp: stamp, frame_id: "map", pose: Pose::planar(estimate) };
        self.write_json(self.channels.pose, tick, &pose);
        let true_pose = PoseInFrame { timestamp: stamp, frame_id: "world", pose: Pose::planar(truth) };
        self.write_json(self.channels.truth, tick, &true_pose);
        let transform = |parent, child, p: Pose2| {
            let q = Pose::planar(p);
            FrameTransform {
                timestamp: stamp,
                parent_frame_id: parent,
                child_frame_id: child,
                translation: q.position,
                rotation: q.orientation,
            }
        };
        let identity = FrameTransform {
            timestamp: stamp,
            parent_frame_id: "world",
            child_frame_id: "map",
            translation: Vector3 { x: 0.0, y: 0.0, z: 0.0 },
            rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        };
        let tf = FrameTransforms {
            transforms: vec![
                identity,
                transform("map", "base_link", estimate),
                transform("world", "base_link_true", truth),
            ],
        };
        self.write_json(self.channels.tf, tick, &tf);
        let finished = matches!(t.status.state, crate::message::TrialState::Finished(_));
        if tick.is_multiple_of(self.map_every_ticks) || finished {
            self.write_map(tick, t.grid);
        }
    }
}
