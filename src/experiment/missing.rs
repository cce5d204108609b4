//! Which trials of an experiment still need running in an output directory: those without a
//! valid `trials/<index>/result.json` (what `explore trial` writes last, and `explore report`
//! merges). A batch scheduler resubmits exactly these (`explore experiment FILE --missing`).

use super::plan::Experiment;
use super::report::TRIAL_RESULT_FILE;
use super::result_line::{ResultStatus, TrialResultLine};
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a trial counts as missing.
#[derive(Debug, Clone, PartialEq)]
pub enum MissingReason {
    /// No `result.json` (the trial never ran, or did not finish).
    NoResult,
    /// The file exists but cannot be read.
    Unreadable(String),
    /// The file is not a result (a torn or hand-edited file).
    Malformed(String),
    /// The result is of another trial (its index or key differ).
    OtherTrial { index: usize, key: String },
    /// The result is of another experiment file (another SHA-256).
    OtherExperiment { sha256: String },
    /// The result records a failure.
    Failed { reason: Option<String> },
}

impl fmt::Display for MissingReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoResult => write!(f, "no {TRIAL_RESULT_FILE}"),
            Self::Unreadable(m) => write!(f, "{TRIAL_RESULT_FILE} cannot be read: {m}"),
            Self::Malformed(m) => write!(f, "{TRIAL_RESULT_FILE} is not a trial result: {m}"),
            Self::OtherTrial { index, key } => {
                write!(f, "{TRIAL_RESULT_FILE} is the result of another trial ({index}, {key})")
            }
            Self::OtherExperiment { sha256 } => {
                write!(f, "{TRIAL_RESULT_FILE} is of another experiment file (sha256 {sha256})")
            }
            Self::Failed { reason } => {
                write!(
                    f,
                    "{TRIAL_RESULT_FILE} records a failure: {}",
                    reason.as_deref().unwrap_or("no reason")
                )
            }
        }
    }
}

/// A trial without a valid result.
#[derive(Debug, Clone, PartialEq)]
pub struct MissingTrial {
    pub index: usize,
    pub key: String,
    pub reason: MissingReason,
}

#[derive(Debug, thiserror::Error)]
pub enum MissingError {
    #[error("{0}: no such directory (is it the experiment's output directory?)")]
    NoDirectory(PathBuf),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Whether `path` holds a valid result of trial `index` (key `key`) of the experiment with file
/// hash `sha256`; `None` if it does.
fn check_result(path: &Path, index: usize, key: &str, sha256: &str) -> Option<MissingReason> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Some(MissingReason::NoResult),
        Err(e) => return Some(MissingReason::Unreadable(e.to_string())),
    };
    let line: TrialResultLine = match serde_json::from_str(&text) {
        Ok(l) => l,
        Err(e) => return Some(MissingReason::Malformed(e.to_string())),
    };
    if line.index != index || line.key != key {
        return Some(MissingReason::OtherTrial { index: line.index, key: line.key });
    }
    if line.experiment_sha256 != sha256 {
        return Some(MissingReason::OtherExperiment { sha256: line.experiment_sha256 });
    }
    if line.status == ResultStatus::Failed || line.summary.is_none() {
        return Some(MissingReason::Failed { reason: line.reason });
    }
    None
}

/// The trials of `experiment` without a valid `dir/trials/<index>/result.json`, in index order.
/// `dir` must exist (a mistyped directory would otherwise make every trial missing).
pub fn missing_trials(experiment: &Experiment, dir: &Path) -> Result<Vec<MissingTrial>, MissingError> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(MissingError::NoDirectory(dir.to_path_buf())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(MissingError::NoDirectory(dir.to_path_buf()));
        }
        Err(e) => return Err(MissingError::Io { path: dir.to_path_buf(), source: e }),
    }
    let run = super::RunDir::new(dir);
    Ok(experiment
        .trials
        .iter()
        .filter_map(|t| {
            let path = run.trial(t.index).join(TRIAL_RESULT_FILE);
            check_result(&path, t.index, &t.key, &experiment.sha256).map(|reason| MissingTrial {
                index: t.index,
                key: t.key.clone(),
                reason,
            })
        })
        .collect())
}
