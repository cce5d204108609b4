//! Where a trial run on its own (`explore run`) writes its outputs unless told:
//! `runs/<world>-<strategy>-seed<seed>`.

use crate::config::TrialConfig;
use std::path::{Path, PathBuf};

/// The directory that holds the default output directories.
pub const RUNS_DIR: &str = "runs";

/// `runs/<world file stem>-<strategy>-seed<seed>`, each `:` of the stem (`gen:office:3`) made a
/// `-`; `world` if the world names no file stem.
pub fn default_run_dir(config: &TrialConfig) -> PathBuf {
    let stem = Path::new(&config.world)
        .file_stem()
        .map_or("world".into(), |s| s.to_string_lossy().replace(':', "-"));
    PathBuf::from(RUNS_DIR).join(format!("{stem}-{}-seed{}", config.strategy, config.seed))
}
