//! Recordings of trials in MCAP, the log format robotics tools open (Foxglove, the official MCAP
//! readers), and the same view served live to Foxglove (feature `foxglove`). A recording holds
//! two views of one trial, both stamped with sim time:
//!
//! - **Foxglove's well-known schemas** in JSON ([`FoxgloveView`], the topics of [`ViewTopic`]),
//!   for the 3D panel and plots: `/explore/<trial>/<robot>/scan` (`foxglove.LaserScan` in
//!   `base_link`), `.../pose` (the estimate, `foxglove.PoseInFrame` in `map`), `.../truth` (the
//!   true pose, in `world`), `.../map` (`foxglove.Grid` of the reflection grid's observed box,
//!   every [`MAP_PERIOD_S`] of sim time), `.../status` (`explore.TrialStatus`), `.../goal`,
//!   `.../path` and `.../frontiers` (`foxglove.SceneUpdate`, when the explorer plans),
//!   `.../segments` (`foxglove.Grid` of `closest-rr-seg`'s segments, at most every
//!   [`MAP_PERIOD_S`]), `.../decision` (`explore.Decision`), and
//!   `/tf` (`world → map`, the identity; `map → base_link`, the estimate; `world →
//!   base_link_true`). `FoxgloveLive` (feature `foxglove`) serves these topics as the trial runs.
//! - **The raw protocol messages**, exactly the payloads the Zenoh deployment sends, on its key
//!   expressions (`explore/<trial>/<robot>/scan`, `…/odom`, `…/truth`, `…/pose`, `…/map/update`,
//!   `…/explorer`, `…/cmd`, and the trial's spec on `…/config`), message encoding
//!   [`RAW_MESSAGE_ENCODING`]; `PROTOCOL.md` has their layout.
//!
//! The trial's spec, map geometry and the program version are also the [`TRIAL_METADATA`]
//! metadata record, and the trial's outcome (`trajectory_sha256`, `run_digest`) the
//! [`RESULT_METADATA`] record. [`replay`] re-runs the recorded trial's SLAM and explorer from the
//! recorded inputs and checks what they compute against the recording.

mod decisions;
mod foxglove_json;
#[cfg(feature = "foxglove")]
mod foxglove_live;
mod foxglove_scene;
mod foxglove_view;
mod mcap_recorder;
mod replay;

pub use decisions::{DecisionLog, decision_table, find_recording, read_decisions};
pub use foxglove_json::schema as foxglove_schema;
#[cfg(feature = "foxglove")]
pub use foxglove_live::{DEFAULT_FOXGLOVE_ADDRESS, FoxgloveLive, LiveSummary, LiveViewError};
pub use foxglove_view::{FoxgloveView, MAP_PERIOD_S, SegmentsMessageError, ViewTopic};
pub use mcap_recorder::{
    McapRecorder, RAW_MESSAGE_ENCODING, RECORDED_RUN_ID, RESULT_METADATA, RecordingError, RecordingSummary,
    TRIAL_METADATA, run_recorded_trial,
};
pub use replay::{Mismatch, ReplayError, ReplayReport, replay};
