//! The supervisor's session log, [`SESSIONS_FILE`]: a [`SessionRecord`] at each session's start and end,
//! appended durably ([`append_session`]) and read back ([`read_sessions`]) for the report's wall time and
//! throughput.

use super::results_store::ResultsError;
use serde::{Deserialize, Serialize};
use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;

/// The supervisor's log of its sessions (one start and, if it was not killed, one end line each),
/// in an experiment's output directory. Bookkeeping for the report's wall time and throughput.
pub const SESSIONS_FILE: &str = "sessions.jsonl";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionEvent {
    Start,
    End,
}

/// One line of [`SESSIONS_FILE`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRecord {
    pub event: SessionEvent,
    /// Wall-clock time of the event, Unix seconds.
    pub unix_s: f64,
    pub workers: usize,
    /// Trials without a result when the session started.
    pub pending: usize,
    /// At the end: trials that got an ok / failed result in this session, and attempts retried.
    #[serde(default)]
    pub completed: usize,
    #[serde(default)]
    pub failed: usize,
    #[serde(default)]
    pub retries: usize,
    #[serde(default)]
    pub wall_time_s: Option<f64>,
}

/// Appends `record` durably.
pub fn append_session(dir: &Path, record: &SessionRecord) -> Result<(), ResultsError> {
    let path = super::RunDir::new(dir).sessions();
    let io = |source| ResultsError::Io { path: path.clone(), source };
    let mut f = OpenOptions::new().append(true).create(true).open(&path).map_err(io)?;
    let text = serde_json::to_string(record)
        .map_err(|e| ResultsError::Encode { index: 0, message: e.to_string() })?;
    f.write_all(format!("{text}\n").as_bytes()).map_err(io)?;
    f.sync_all().map_err(io)
}

/// The sessions recorded in `dir` (none if the file is missing); unreadable lines are skipped.
pub fn read_sessions(dir: &Path) -> Vec<SessionRecord> {
    let Ok(text) = std::fs::read_to_string(super::RunDir::new(dir).sessions()) else { return Vec::new() };
    text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}

/// Current wall-clock time in Unix seconds (for bookkeeping only).
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}
