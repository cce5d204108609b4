//! What a run of an experiment does around the supervisor: it checks the worlds up front, opens
//! the results, keeps the experiment file beside them, and logs each session's start and end
//! ([`open_run`] does all of it before the first trial).

use super::plan::Experiment;
use super::results_store::{ResultsError, ResultsStore};
use super::run_dir::RunDir;
use super::session_log::{SessionEvent, SessionRecord, append_session, unix_now_s};
use super::supervisor::SessionTotals;
use crate::output::{OutputError, write_atomically};
use crate::runtime::{TrialError, TrialSetup};
use crate::world::{FreeRule, StartPose, WorldError, resolve_world};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The copy of the experiment file in a run's output directory (and a worker's).
pub const EXPERIMENT_COPY_FILE: &str = "experiment.toml";

/// A world of the experiment that cannot host its trials.
#[derive(Debug, thiserror::Error)]
pub enum WorldCheckError {
    #[error("world '{name}': --world {arg}")]
    Resolve {
        name: String,
        arg: String,
        #[source]
        source: WorldError,
    },
    #[error("world '{name}': --world {arg}: the map has no free cell")]
    NoFreeCell { name: String, arg: String },
    #[error("world '{name}'")]
    Start {
        name: String,
        #[source]
        source: TrialError,
    },
}

/// Loads each world of the experiment once (with each start pose it is given) and checks the
/// start pose, so a bad world fails the whole run up front rather than every trial three times.
pub fn check_worlds(experiment: &Experiment) -> Result<(), WorldCheckError> {
    let mut seen = BTreeSet::new();
    for t in &experiment.trials {
        let start_key = t.config.start.map(|s| match s {
            StartPose::Auto => None,
            StartPose::At(p) => Some((p.x_m.to_bits(), p.y_m.to_bits())),
        });
        if !seen.insert((t.config.world.clone(), start_key)) {
            continue;
        }
        let (name, arg) = (&t.world, &t.config.world);
        let spec = resolve_world(arg, FreeRule::MapServer).map_err(|source| WorldCheckError::Resolve {
            name: name.clone(),
            arg: arg.clone(),
            source,
        })?;
        let start = spec
            .start_pose(t.config.start)
            .ok_or_else(|| WorldCheckError::NoFreeCell { name: name.clone(), arg: arg.clone() })?;
        TrialSetup::new(Arc::new(spec.world), start, &t.config)
            .map_err(|source| WorldCheckError::Start { name: name.clone(), source })?;
    }
    Ok(())
}

/// Keeps `bytes` (the experiment file's) as `out/experiment.toml`, through a temporary file and a
/// rename, unless it is there already (a resumed run keeps its first copy).
pub fn keep_experiment_copy(out: &Path, bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let copy = super::RunDir::new(out).experiment_copy();
    if copy.exists() { Ok(copy) } else { write_atomically(out, EXPERIMENT_COPY_FILE, bytes) }
}

/// The start and end lines of one session in a run's `sessions.jsonl`.
#[derive(Debug, Clone)]
pub struct SessionBooks {
    out: PathBuf,
    workers: usize,
    pending: usize,
}

impl SessionBooks {
    /// Logs the start of a session in `out` with `workers` local workers and `pending` trials
    /// without a result.
    pub fn start(out: &Path, workers: usize, pending: usize) -> Result<Self, ResultsError> {
        let books = Self { out: out.to_path_buf(), workers, pending };
        books.append(SessionEvent::Start, &SessionTotals::default(), None)?;
        Ok(books)
    }

    /// Logs the end of the session, with what it achieved.
    pub fn end(&self, totals: &SessionTotals) -> Result<(), ResultsError> {
        self.append(SessionEvent::End, totals, Some(totals.wall_time_s))
    }

    fn append(
        &self,
        event: SessionEvent,
        t: &SessionTotals,
        wall_time_s: Option<f64>,
    ) -> Result<(), ResultsError> {
        let record = SessionRecord {
            event,
            unix_s: unix_now_s(),
            workers: self.workers,
            pending: self.pending,
            completed: t.completed,
            failed: t.failed,
            retries: t.retries,
            wall_time_s,
        };
        append_session(&self.out, &record)
    }
}

/// A run of an experiment, ready for its supervisor ([`open_run`]).
pub struct OpenedRun {
    pub store: ResultsStore,
    /// What opening the results found, a line each ([`super::OpenReport::warnings`]).
    pub warnings: Vec<String>,
    /// The session's start, logged; log its end with [`SessionBooks::end`].
    pub books: SessionBooks,
    /// Trials without a result, which this session runs.
    pub pending: usize,
}

/// Why a run could not start; nothing of an earlier session's results is lost.
#[derive(Debug, thiserror::Error)]
pub enum RunOpenError {
    #[error(transparent)]
    Worlds(#[from] WorldCheckError),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("copying the experiment file to {path}: {source}")]
    Copy { path: PathBuf, source: OutputError },
}

/// Starts a session of `experiment` (whose file holds `file_bytes`) in `run` with `workers`
/// local workers: checks its worlds, opens the results (`resume`: keep those there), keeps the
/// experiment file and logs the session's start.
pub fn open_run(
    experiment: &Experiment,
    run: &RunDir,
    file_bytes: &[u8],
    resume: bool,
    workers: usize,
) -> Result<OpenedRun, RunOpenError> {
    check_worlds(experiment)?;
    let (store, opened) = ResultsStore::open(run.root(), Some(&experiment.sha256), resume)?;
    let warnings = opened.warnings(store.path());
    keep_experiment_copy(run.root(), file_bytes)
        .map_err(|source| RunOpenError::Copy { path: run.experiment_copy(), source })?;
    let pending = experiment.trials.len() - store.results().len();
    let books = SessionBooks::start(run.root(), workers, pending)?;
    Ok(OpenedRun { store, warnings, books, pending })
}
