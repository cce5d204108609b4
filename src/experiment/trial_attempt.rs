//! What one attempt of an experiment's trial leaves in its directory (`trials/<index>/`): the
//! trial's outputs, `trial.toml`, an optional `trial.mcap`, and last `result.json`, whose presence
//! means the others are complete.

use super::plan::{Experiment, PlannedTrial};
use super::report::TRIAL_RESULT_FILE;
use super::result_line::{TrialResultLine, reproduce_command};
use crate::output::{OutputError, write_atomically, write_trial_outputs};
use crate::recording::{RecordingError, RecordingSummary};
use crate::runtime::{ProcessMemory, TrialResult};
use std::path::{Path, PathBuf};

/// The trial configuration file `explore trial` writes next to a trial's outputs (what
/// `explore run --config` takes).
pub const TRIAL_CONFIG_FILE: &str = "trial.toml";
/// The recording a trial of an experiment with `record = true` writes next to its outputs.
pub const TRIAL_RECORDING_FILE: &str = "trial.mcap";

/// Why a finished attempt's files could not all be written; `result.json` is then absent, so the
/// attempt counts as failed.
#[derive(Debug, thiserror::Error)]
pub enum AttemptWriteError {
    #[error("writing the outputs of trial {key}: {source}")]
    Outputs { key: String, source: OutputError },
    /// The trial's outputs are written; its recording is not, so the attempt failed.
    #[error("recording trial {key}: {source}")]
    Recording { key: String, source: RecordingError },
    #[error("writing the result of trial {key}: {source}")]
    Result { key: String, source: OutputError },
}

/// Writes `trial`'s configuration as `dir/trial.toml`, then `line` as `dir/result.json` (each
/// through a temporary file and a rename; `result.json` last, so that its presence means the
/// trial's files are complete).
pub fn write_trial_result(
    dir: &Path,
    trial: &PlannedTrial,
    line: &TrialResultLine,
) -> Result<PathBuf, OutputError> {
    let encode = |name: &str, message: String| OutputError::Encode { path: dir.join(name), message };
    let toml = toml::to_string(&trial.trial_file).map_err(|e| encode(TRIAL_CONFIG_FILE, e.to_string()))?;
    let header = format!("# Trial {} ({}) of experiment {}\n", trial.index, trial.key, line.experiment);
    write_atomically(dir, TRIAL_CONFIG_FILE, format!("{header}{toml}").as_bytes())?;
    let json = serde_json::to_string_pretty(line).map_err(|e| encode(TRIAL_RESULT_FILE, e.to_string()))?;
    write_atomically(dir, TRIAL_RESULT_FILE, format!("{json}\n").as_bytes())
}

/// Ends attempt number `attempt` of `trial`, which gave `result` (and `recording`, for an
/// experiment with `record = true`): writes the trial's outputs into `dir`, checks the recording,
/// then writes `trial.toml` and `result.json`. Returns the result line written, with this
/// process's peak memory and a reproduce command that points at `dir/trial.toml`.
pub fn finish_attempt(
    experiment: &Experiment,
    trial: &PlannedTrial,
    dir: &Path,
    result: &TrialResult,
    recording: Option<Result<RecordingSummary, RecordingError>>,
    attempt: u32,
) -> Result<TrialResultLine, AttemptWriteError> {
    let key = || trial.key.clone();
    write_trial_outputs(dir, result).map_err(|source| AttemptWriteError::Outputs { key: key(), source })?;
    if let Some(Err(source)) = recording {
        return Err(AttemptWriteError::Recording { key: key(), source });
    }
    let abs_dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let reproduce = reproduce_command(trial, Some(&abs_dir.join(TRIAL_CONFIG_FILE)));
    let mut line = TrialResultLine::ok(experiment, trial, &result.summary, reproduce);
    line.attempts = attempt;
    line.peak_rss_kib = ProcessMemory::now().map(|m| m.peak_resident_kib);
    line.trial_dir = Some(dir.to_string_lossy().into_owned());
    write_trial_result(dir, trial, &line)
        .map_err(|source| AttemptWriteError::Result { key: key(), source })?;
    Ok(line)
}
