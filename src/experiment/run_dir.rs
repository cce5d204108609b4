//! [`RunDir`]: an experiment's output directory, the one place that knows where each of its files
//! lives: `results.jsonl`, `sessions.jsonl`, `experiment.toml`, `trials/<index>/`, `report.md`
//! and `figures/`.

use super::report::{FIGURES_DIR, REPORT_FILE};
use super::results_store::RESULTS_FILE;
use super::run_setup::EXPERIMENT_COPY_FILE;
use super::session_log::SESSIONS_FILE;
use crate::output::RUNS_DIR;
use std::path::{Path, PathBuf};

/// The subdirectory holding one directory per trial, named by its index.
pub const TRIALS_DIR: &str = "trials";

/// An experiment's output directory (`--out`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `runs/<experiment name>`, where an experiment writes unless told.
    pub fn default_for(experiment_name: &str) -> Self {
        Self::new(Path::new(RUNS_DIR).join(experiment_name))
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `results.jsonl`: one line per trial with a result.
    pub fn results(&self) -> PathBuf {
        self.root.join(RESULTS_FILE)
    }

    /// `sessions.jsonl`: each supervisor session's start and end.
    pub fn sessions(&self) -> PathBuf {
        self.root.join(SESSIONS_FILE)
    }

    /// `experiment.toml`: the experiment file as the run's first session read it.
    pub fn experiment_copy(&self) -> PathBuf {
        self.root.join(EXPERIMENT_COPY_FILE)
    }

    /// `trials/`: the trials' own directories.
    pub fn trials(&self) -> PathBuf {
        self.root.join(TRIALS_DIR)
    }

    /// `trials/<index>` relative to the run directory, as `result.json` names it.
    pub fn trial_relative(index: usize) -> String {
        format!("{TRIALS_DIR}/{index}")
    }

    /// `trials/<index>/`: trial `index`'s outputs, `trial.toml` and `result.json`.
    pub fn trial(&self, index: usize) -> PathBuf {
        self.trials().join(index.to_string())
    }

    /// `report.md`.
    pub fn report(&self) -> PathBuf {
        self.root.join(REPORT_FILE)
    }

    /// `figures/`: the report's figures.
    pub fn figures(&self) -> PathBuf {
        self.root.join(FIGURES_DIR)
    }
}

impl AsRef<Path> for RunDir {
    fn as_ref(&self) -> &Path {
        &self.root
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_of_a_run_lives_under_its_root() {
        let run = RunDir::new("/tmp/r");
        assert_eq!(run.results(), Path::new("/tmp/r/results.jsonl"));
        assert_eq!(run.sessions(), Path::new("/tmp/r/sessions.jsonl"));
        assert_eq!(run.experiment_copy(), Path::new("/tmp/r/experiment.toml"));
        assert_eq!(run.trial(12), Path::new("/tmp/r/trials/12"));
        assert_eq!(run.root().join(RunDir::trial_relative(12)), run.trial(12));
        assert_eq!(run.report(), Path::new("/tmp/r/report.md"));
        assert_eq!(run.figures(), Path::new("/tmp/r/figures"));
        assert_eq!(RunDir::default_for("holz2010").root(), Path::new("runs/holz2010"));
    }
}
