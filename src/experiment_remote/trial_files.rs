//! A remote trial's report as the supervisor records it: its output files stored in the run's
//! output directory (`trials/<index>/`), its result line read back as the attempt's outcome.

use super::wire::{ReportedOutcome, ResultReport, TrialFile};
use crate::experiment::{
    AttemptFailure, AttemptOutcome, PlannedTrial, RunDir, TRIAL_CONFIG_FILE, TRIAL_RESULT_FILE,
    TrialResultLine, reproduce_command,
};
use crate::output::OutputError;
use std::path::{Path, PathBuf};

/// Why a remote trial's files could not be stored.
#[derive(Debug, thiserror::Error)]
pub(super) enum StoreFilesError {
    #[error("{}: {source}", dir.display())]
    CreateDir { dir: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Write(#[from] OutputError),
}

/// Writes a remote trial's files into `dir` (plain names only; `result.json` is written by the
/// caller); whether `trial.toml` was among them.
pub(super) fn store_files(dir: &Path, files: &[TrialFile]) -> Result<bool, StoreFilesError> {
    std::fs::create_dir_all(dir)
        .map_err(|source| StoreFilesError::CreateDir { dir: dir.to_path_buf(), source })?;
    let mut has_config = false;
    for f in files {
        let plain = !f.name.starts_with('.') && crate::key_segment::is_key_segment(&f.name);
        if !plain || f.name == TRIAL_RESULT_FILE {
            continue;
        }
        crate::output::write_atomically(dir, &f.name, &f.bytes)?;
        has_config |= f.name == TRIAL_CONFIG_FILE;
    }
    Ok(has_config)
}

/// The outcome of `trial`'s attempt that a worker reported: its files stored under the run
/// directory `out` (and its `result.json`, pointing at them), its result line; a failure the
/// worker reported or a result that does not decode is a failed attempt.
pub(super) fn record_report(out: &Path, trial: &PlannedTrial, report: ResultReport) -> AttemptOutcome {
    let worker = report.worker;
    let json = match report.outcome {
        ReportedOutcome::Failed { reason } => {
            return AttemptOutcome::Failed(AttemptFailure::OnWorker { worker, reason });
        }
        ReportedOutcome::Finished { result_json } => result_json,
    };
    let mut line: TrialResultLine = match serde_json::from_str(&json) {
        Ok(l) => l,
        Err(e) => {
            return AttemptOutcome::Failed(AttemptFailure::BadReport { worker, message: e.to_string() });
        }
    };
    let rel = RunDir::trial_relative(trial.index);
    let dir = out.join(&rel);
    match store_files(&dir, &report.files) {
        Ok(has_config) => {
            line.trial_dir = Some(rel);
            if has_config {
                let abs = std::fs::canonicalize(&dir).unwrap_or(dir.clone());
                line.reproduce = reproduce_command(trial, Some(&abs.join(TRIAL_CONFIG_FILE)));
            }
            if let Ok(text) = serde_json::to_string_pretty(&line) {
                let _ =
                    crate::output::write_atomically(&dir, TRIAL_RESULT_FILE, format!("{text}\n").as_bytes());
            }
        }
        Err(e) => tracing::warn!(trial = trial.index, %worker, error = %e, "cannot store the trial's files"),
    }
    AttemptOutcome::Finished(Box::new(line))
}
