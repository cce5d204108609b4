//! A remote trial's output files as the supervisor stores them in the run's output directory.

use super::wire::TrialFile;
use crate::experiment::{TRIAL_CONFIG_FILE, TRIAL_RESULT_FILE};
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
