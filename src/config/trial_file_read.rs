//! Reading a trial configuration file ([`TrialFile::read`]) and why it can fail.

use super::TrialFile;
use std::path::Path;

/// Why a trial configuration file could not be read. The message does not name the file: the
/// caller does (`explore run` says `--config PATH: …`).
#[derive(Debug, thiserror::Error)]
pub enum TrialFileError {
    #[error(transparent)]
    Read(#[from] std::io::Error),
    #[error(transparent)]
    Parse(#[from] toml::de::Error),
}

impl TrialFile {
    /// Reads and parses the TOML file at `path`.
    pub fn read(path: &Path) -> Result<Self, TrialFileError> {
        let text = std::fs::read_to_string(path)?;
        Ok(Self::from_toml(&text)?)
    }
}
