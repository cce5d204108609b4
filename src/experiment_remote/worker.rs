//! The remote worker (`explore worker`): joins a supervisor, keeps a local copy of its experiment,
//! runs the trials it is leased as child processes ([`ChildTrials`], as the supervisor's local
//! workers do), and sends back each result with the trial's files, until the experiment is done.

use super::wire::{ExperimentOffer, LeaseGrant, LeaseReply, ReportedOutcome, ResultReport, TrialFile};
use super::worker_events::{WorkerError, WorkerEvent};
use super::{
    RemoteKeys, TRIAL_FILES_LIMIT_BYTES, discover, experiment_id, request_lease, send_result,
    supervisor_alive, validate_worker_id,
};
use crate::experiment::{
    AttemptFailure, AttemptOutcome, ChildTrials, EXPERIMENT_COPY_FILE, Experiment, TrialDeploy, TrialExecutor,
};
use crate::output::write_atomically;
use crate::transport::{SessionOptions, open_session};
use std::future::Future;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;
use zenoh::Session;

/// How long a worker waits for the supervisor to acknowledge one try of delivering a result.
const RESULT_TIMEOUT: Duration = Duration::from_secs(10);
/// The pause after the first failed try of delivering a result; it doubles after each failed
/// try, up to [`RESULT_BACKOFF_MAX`], and the worker gives up once its patience has passed since
/// the first try (a link that is down fails a query at once: without the pauses every try would
/// be spent within milliseconds).
pub const RESULT_BACKOFF_FIRST: Duration = Duration::from_millis(250);
pub const RESULT_BACKOFF_MAX: Duration = Duration::from_secs(8);
/// Where, in the worker's experiment directory, a result waits until the supervisor answers it:
/// one file per lease, offered again by a worker restarted with the same `--out` and `--id`.
pub const PENDING_RESULTS_DIR: &str = "pending";

/// How a worker joins and works.
#[derive(Debug, Clone)]
pub struct WorkerOptions {
    /// Its Zenoh session (typically `connect: ["tcp/SUPERVISOR:7447"]`).
    pub session: SessionOptions,
    /// Its name in the supervisor's books and log (see [`validate_worker_id`]).
    pub id: String,
    /// Trials run in parallel.
    pub slots: usize,
    /// Working directory: `out/<experiment>-<id>/experiment.toml` and `trials/<index>/`.
    pub out: PathBuf,
    /// The `explore` executable the trials run with.
    pub exe: PathBuf,
    /// Serve only the experiment whose file's SHA-256 starts with this.
    pub experiment_sha256: Option<String>,
    /// How long to wait for a supervisor, at start and when it stops answering, before giving up.
    pub patience: Duration,
}

/// What a worker did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerSummary {
    /// Attempts it ran.
    pub attempts: usize,
}

type Observer = dyn for<'a> Fn(&WorkerEvent<'a>) + Send + Sync;

struct Worker {
    session: Session,
    /// [`PENDING_RESULTS_DIR`] of the experiment's directory.
    pending: PathBuf,
    keys: RemoteKeys,
    id: String,
    experiment: Experiment,
    trials: Arc<ChildTrials>,
    patience: Duration,
    stop: CancellationToken,
    observer: Arc<Observer>,
}

/// Runs a worker until the supervisor says the experiment is done (its summary), it fails, or
/// `shutdown` completes (then [`WorkerError::Interrupted`]; `shutdown` is first polled once the
/// worker has joined, e.g. `tokio::signal::ctrl_c`). What it does goes to `observer`. Call it
/// within a tokio runtime that has time and I/O enabled.
pub async fn run_worker(
    options: WorkerOptions,
    shutdown: impl Future<Output = ()> + Send + 'static,
    observer: impl for<'a> Fn(&WorkerEvent<'a>) + Send + Sync + 'static,
) -> Result<WorkerSummary, WorkerError> {
    validate_worker_id(&options.id)?;
    let session = open_patiently(&options.session, options.patience).await?;
    let offer = discover(&session, options.experiment_sha256.as_deref(), options.patience).await?;
    let (file, experiment) = local_copy(&options.out, &offer)?;
    let keys = RemoteKeys::new(&experiment.sha256);
    let token_key = keys.worker_token(&options.id);
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(|e| WorkerError::Token { key: token_key, message: e.to_string() })?;
    let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let id = options.id;
    let slots = options.slots;
    observer(&WorkerEvent::Joined { worker: &id, experiment: &experiment, slots, dir: &dir });
    let pending = dir.join(PENDING_RESULTS_DIR);
    let mut trials = ChildTrials::new(options.exe, file, &experiment, dir, TrialDeploy::InProcess);
    // `publish = true`: the worker's trials go on the network it joined, where the supervisor is.
    if experiment.publish
        && let Some(endpoint) = options.session.connect.first().or(options.session.listen.first())
    {
        trials = trials.publishing_on(endpoint.clone());
    }
    let trials = Arc::new(trials);
    let stop = CancellationToken::new();
    let observer: Arc<Observer> = Arc::new(observer);
    let w = Arc::new(Worker {
        session,
        pending,
        keys,
        id: id.clone(),
        experiment,
        trials,
        patience: options.patience,
        stop: stop.clone(),
        observer: observer.clone(),
    });
    let signal = {
        let stop = stop.clone();
        tokio::spawn(async move {
            tokio::select! {
                _ = stop.cancelled() => false,
                _ = shutdown => { stop.cancel(); true }
            }
        })
    };
    offer_pending(&w).await;
    let mut tasks = tokio::task::JoinSet::new();
    for slot in 0..slots {
        tasks.spawn(run_slot(w.clone(), slot));
    }
    let mut first_error = None;
    let mut ran = 0;
    while let Some(r) = tasks.join_next().await {
        match r {
            Ok(Ok(n)) => ran += n,
            Ok(Err(e)) => {
                stop.cancel();
                first_error.get_or_insert(e);
            }
            Err(e) => {
                stop.cancel();
                first_error.get_or_insert(WorkerError::SlotTask(e.to_string()));
            }
        }
    }
    stop.cancel();
    let interrupted = signal.await.unwrap_or(false);
    drop(token);
    let session = w.session.clone();
    let _ = tokio::time::timeout(Duration::from_secs(2), session.close()).await;
    match first_error {
        Some(e) => Err(e),
        None if interrupted => Err(WorkerError::Interrupted { attempts: ran }),
        None => {
            observer(&WorkerEvent::Done { worker: &id, attempts: ran });
            Ok(WorkerSummary { attempts: ran })
        }
    }
}

/// Opens the session, retrying until `patience` (a worker may start before its supervisor).
async fn open_patiently(options: &SessionOptions, patience: Duration) -> Result<Session, WorkerError> {
    let started = Instant::now();
    loop {
        match open_session(options).await {
            Ok(s) => return Ok(s),
            Err(source) if started.elapsed() >= patience => {
                return Err(WorkerError::Unreachable { waited_s: patience.as_secs_f64(), source });
            }
            Err(e) => {
                tracing::info!(error = %e, "cannot reach the supervisor yet");
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
        }
    }
}

/// The experiment as the supervisor serves it, written to a directory of `out` and resolved here.
fn local_copy(out: &Path, offer: &ExperimentOffer) -> Result<(PathBuf, Experiment), WorkerError> {
    let dir = out.join(format!("{}-{}", offer.name, experiment_id(&offer.sha256)));
    std::fs::create_dir_all(&dir).map_err(|source| WorkerError::Io { path: dir.clone(), source })?;
    let path = write_atomically(&dir, EXPERIMENT_COPY_FILE, &offer.file_bytes)?;
    let path = std::fs::canonicalize(&path).unwrap_or(path);
    let experiment = Experiment::load(&path)
        .map_err(|e| WorkerError::Unresolved { name: offer.name.clone(), source: Box::new(e) })?;
    if experiment.sha256 != offer.sha256 || experiment.trials.len() as u64 != offer.trials {
        return Err(WorkerError::Mismatch {
            name: offer.name.clone(),
            sha256: offer.sha256.clone(),
            trials: offer.trials,
            local_sha256: experiment.sha256,
            local_trials: experiment.trials.len(),
        });
    }
    Ok((path, experiment))
}

/// One slot: asks for a trial, runs it, reports, until the supervisor says done. Returns the
/// number of attempts it ran.
async fn run_slot(w: Arc<Worker>, slot: usize) -> Result<usize, WorkerError> {
    let mut ran = 0;
    let mut unanswered_since: Option<Instant> = None;
    while !w.stop.is_cancelled() {
        let reply = tokio::select! {
            _ = w.stop.cancelled() => break,
            r = request_lease(&w.session, &w.keys, &w.id) => r,
        };
        let pause = match reply {
            Ok(Some(LeaseReply::Granted(grant))) => {
                unanswered_since = None;
                ran += 1;
                run_lease(&w, slot, grant).await;
                continue;
            }
            Ok(Some(LeaseReply::Wait { retry_after_ms })) => {
                unanswered_since = None;
                Duration::from_millis(retry_after_ms.min(5000))
            }
            Ok(Some(LeaseReply::Done)) => {
                w.stop.cancel();
                break;
            }
            Ok(Some(LeaseReply::Refused { reason })) => return Err(WorkerError::Refused { reason }),
            Ok(None) | Err(_) => {
                if let Err(e) = &reply {
                    tracing::warn!(error = %e, "lease request failed");
                }
                let since = *unanswered_since.get_or_insert_with(Instant::now);
                if since.elapsed() >= w.patience {
                    let waited_s = since.elapsed().as_secs_f64();
                    // Its token tells a supervisor that is up but unreachable by queries from
                    // one that is gone; gone, it may have finished or been stopped: a worker
                    // that never heard "done" cannot tell which.
                    return Err(match supervisor_alive(&w.session, &w.keys).await {
                        Ok(false) => WorkerError::SupervisorGone { key: w.keys.supervisor_token(), waited_s },
                        _ => WorkerError::Silent { waited_s },
                    });
                }
                Duration::from_millis(500)
            }
        };
        tokio::select! {
            _ = w.stop.cancelled() => break,
            _ = tokio::time::sleep(pause) => {}
        }
    }
    Ok(ran)
}

/// The trial's files to send back (plain files of its directory, up to the size limit).
fn collect_trial_files(dir: &Path) -> Vec<TrialFile> {
    let mut files = Vec::new();
    let mut total = 0;
    let Ok(entries) = std::fs::read_dir(dir) else { return files };
    let mut paths: Vec<PathBuf> = entries.flatten().map(|e| e.path()).filter(|p| p.is_file()).collect();
    paths.sort();
    for p in paths {
        let Some(name) = p.file_name().and_then(|n| n.to_str()).map(str::to_string) else { continue };
        if name.starts_with('.') {
            continue;
        }
        match std::fs::read(&p) {
            Ok(bytes) if total + bytes.len() <= TRIAL_FILES_LIMIT_BYTES => {
                total += bytes.len();
                files.push(TrialFile { name, bytes });
            }
            Ok(bytes) => {
                tracing::warn!(file = %p.display(), bytes = bytes.len(), "not sent: over the size limit")
            }
            Err(e) => tracing::warn!(file = %p.display(), error = %e, "cannot read a trial file"),
        }
    }
    files
}

/// Runs the attempt of `grant` and sends its outcome, trying again after pauses from
/// [`RESULT_BACKOFF_FIRST`] doubling to [`RESULT_BACKOFF_MAX`] for the worker's patience.
async fn run_lease(w: &Arc<Worker>, slot: usize, grant: LeaseGrant) {
    let index = grant.index as usize;
    (w.observer)(&WorkerEvent::Leased { worker: &w.id, slot, grant: &grant });
    let trial = w.experiment.trials.get(index).filter(|t| t.key == grant.key).cloned();
    let outcome = match trial {
        None => AttemptOutcome::Failed(AttemptFailure::UnknownTrial { index, key: grant.key.clone() }),
        Some(trial) => {
            let cancel = Arc::new(AtomicBool::new(false));
            let (trials, flag, attempt) = (w.trials.clone(), cancel.clone(), grant.attempt);
            let mut job = tokio::task::spawn_blocking(move || trials.run_attempt(&trial, attempt, &flag));
            let joined = tokio::select! {
                r = &mut job => r,
                _ = w.stop.cancelled() => {
                    cancel.store(true, Ordering::SeqCst);
                    job.await
                }
            };
            joined.unwrap_or_else(|e| AttemptOutcome::Failed(AttemptFailure::Task { message: e.to_string() }))
        }
    };
    if w.stop.is_cancelled() {
        return;
    }
    let (outcome, files) = match outcome {
        AttemptOutcome::Finished(line) => match serde_json::to_string(&line) {
            Ok(result_json) => {
                (ReportedOutcome::Finished { result_json }, collect_trial_files(&w.trials.trial_dir(index)))
            }
            Err(e) => (ReportedOutcome::Failed { reason: format!("cannot encode the result: {e}") }, vec![]),
        },
        AttemptOutcome::Failed(failure) => (ReportedOutcome::Failed { reason: failure.to_string() }, vec![]),
    };
    let report = ResultReport {
        lease_id: grant.lease_id,
        worker: w.id.clone(),
        index: grant.index,
        attempt: grant.attempt,
        outcome,
        files,
    };
    let kept = keep_pending(w, &report);
    match deliver(w, &report).await {
        Some(reply) => {
            forget_pending(kept.as_deref());
            let event =
                WorkerEvent::Reported { worker: &w.id, slot, index, outcome: &report.outcome, reply: &reply };
            (w.observer)(&event);
        }
        None => (w.observer)(&WorkerEvent::NotTaken { worker: &w.id, slot, index, kept: kept.as_deref() }),
    }
}

/// The file a result waits in until the supervisor answers it; `None` if it cannot be written
/// (the result is still sent).
fn keep_pending(w: &Worker, report: &ResultReport) -> Option<PathBuf> {
    let name = format!("lease-{}.result", report.lease_id);
    let written = std::fs::create_dir_all(&w.pending)
        .map_err(|source| crate::output::OutputError::Io { path: w.pending.clone(), source })
        .and_then(|()| crate::output::write_atomically(&w.pending, &name, &super::wire::encode(report)));
    match written {
        Ok(path) => Some(path),
        Err(e) => {
            tracing::warn!(error = %e, "cannot keep the result on disk until it is acknowledged");
            None
        }
    }
}

fn forget_pending(path: Option<&Path>) {
    if let Some(p) = path
        && let Err(e) = std::fs::remove_file(p)
    {
        tracing::warn!(file = %p.display(), error = %e, "cannot remove an acknowledged result");
    }
}

/// Offers the results an earlier run of this worker kept ([`PENDING_RESULTS_DIR`]) before it
/// asks for new trials: a supervisor takes one whose trial it has not handed to anyone else
/// since ([`ResultReply::Accepted`]); answered either way, the file goes.
async fn offer_pending(w: &Worker) {
    let Ok(entries) = std::fs::read_dir(&w.pending) else { return };
    let mut paths: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "result"))
        .collect();
    paths.sort();
    for path in paths {
        let report = match std::fs::read(&path).map(|b| super::wire::decode::<ResultReport>(&b)) {
            Ok(Ok(r)) if r.worker == w.id => r,
            Ok(Ok(r)) => {
                tracing::warn!(file = %path.display(), worker = %r.worker, "a kept result of another worker id; left alone");
                continue;
            }
            Ok(Err(e)) => {
                tracing::warn!(file = %path.display(), error = %e, "a kept result that does not decode; left alone");
                continue;
            }
            Err(e) => {
                tracing::warn!(file = %path.display(), error = %e, "cannot read a kept result");
                continue;
            }
        };
        let index = report.index as usize;
        if let Some(reply) = deliver(w, &report).await {
            forget_pending(Some(&path));
            (w.observer)(&WorkerEvent::Offered { worker: &w.id, index, path: &path, reply: &reply });
        }
    }
}

/// Sends `report` until the supervisor answers, pausing [`RESULT_BACKOFF_FIRST`] after the first
/// failed try and twice as long after each next one (at most [`RESULT_BACKOFF_MAX`]), for the
/// worker's patience in all; `None` if no answer came by then or the worker stopped.
async fn deliver(w: &Worker, report: &ResultReport) -> Option<super::wire::ResultReply> {
    let index = report.index;
    let first_try = Instant::now();
    let mut pause = RESULT_BACKOFF_FIRST;
    for attempt in 1.. {
        match send_result(&w.session, &w.keys, report, RESULT_TIMEOUT).await {
            Ok(Some(reply)) => return Some(reply),
            Ok(None) => tracing::warn!(trial = index, attempt, "no acknowledgement of the result"),
            Err(e) => tracing::warn!(trial = index, attempt, error = %e, "sending the result failed"),
        }
        if first_try.elapsed() + pause > w.patience {
            break;
        }
        tokio::select! {
            _ = w.stop.cancelled() => return None,
            _ = tokio::time::sleep(pause) => {}
        }
        pause = (pause * 2).min(RESULT_BACKOFF_MAX);
    }
    None
}
