//! [`McapRecorder`]: an in-process trial written to an MCAP file as it runs.

use super::foxglove_json::schema;
use super::foxglove_view::{FoxgloveView, ViewTopic};
use crate::codec::{self, ExplorerTick, SCHEMA_VERSION, TrialSpec, WireMessage};
use crate::config::TrialConfig;
use crate::experiment::PROGRAM_VERSION;
use crate::message::Tick;
use crate::message::TrialStatus;
use crate::runtime::{
    ObserverFanOut, TickMessages, TickObserver, TrialResult, TrialSetup, TrialSummary, run_trial_observed,
};
use crate::trial_keys::{Channel, DEFAULT_ROBOT, InvalidKeySegment, TrialKeys};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The message encoding of the raw protocol channels: the payloads of the Zenoh deployment,
/// header and bincode body as `PROTOCOL.md` describes them.
pub const RAW_MESSAGE_ENCODING: &str = "x-explore-codec";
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
    #[error("encoding a {schema} message: {source}")]
    Json { schema: &'static str, source: serde_json::Error },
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
    view: BTreeMap<ViewTopic, u16>,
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
    view: FoxgloveView,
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
        let view = FoxgloveView::new(&keys, config.dt_s);
        let mut topics = BTreeMap::new();
        let mut view_channels = BTreeMap::new();
        for topic in ViewTopic::ALL {
            let name = topic.schema_name();
            let text = schema(name).map(|s| s.to_string()).unwrap_or_default();
            // The writer stores a schema once, however many channels share it.
            let schema_id = writer.add_schema(name, "jsonschema", text.as_bytes()).map_err(mcap_err)?;
            let id = writer
                .add_channel(schema_id, &view.topic(topic), "json", &BTreeMap::new())
                .map_err(mcap_err)?;
            view_channels.insert(topic, id);
            topics.insert(id, view.topic(topic));
        }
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
        topics.insert(raw_spec, keys.config());
        topics.extend(raw.iter().map(|(c, id)| (*id, keys.channel(*c))));
        let mut recorder = Self {
            path: path.to_path_buf(),
            partial,
            writer: Some(writer),
            channels: Channels { view: view_channels, raw, raw_spec },
            view,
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
        self.view.prefix().to_string()
    }

    fn time_ns(&self, tick: Tick) -> u64 {
        self.view.time_ns(tick)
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
        match codec::encode_with_header(message, header, codec::Seal::Unsealed) {
            Ok(bytes) => self.write(channel_id, tick, &bytes),
            Err(source) => {
                self.error.get_or_insert(RecordingError::Codec { kind: M::KIND.as_str(), source });
            }
        }
    }

    fn raw_id(&self, channel: Channel) -> u16 {
        self.channels.raw[&channel]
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
    let mut status = |t: &TickMessages<'_>| on_status(t.status);
    let result =
        run_trial_observed(config, setup, &mut ObserverFanOut::new([&mut status as _, &mut recorder as _]));
    recorder.record_result(&result.summary);
    Ok((result, recorder.finish()))
}

impl TickObserver for McapRecorder {
    fn on_tick(&mut self, t: &TickMessages<'_>) {
        if self.error.is_some() {
            return;
        }
        let tick = t.true_pose.tick;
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
        }
        // The view.
        for topic in ViewTopic::ALL {
            match self.view.message(topic, t) {
                Ok(Some(bytes)) => self.write(self.channels.view[&topic], tick, &bytes),
                Ok(None) => {}
                Err(source) => {
                    self.error.get_or_insert(RecordingError::Json { schema: topic.schema_name(), source });
                }
            }
        }
    }
}
