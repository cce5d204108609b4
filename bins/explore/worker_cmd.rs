//! `explore worker`: pulls trials of an experiment from a supervisor over Zenoh
//! (`explore experiment FILE --listen tcp/HOST:PORT`), runs each as a child process
//! (`explore trial ...`, as the supervisor's local workers do), and sends back its result and
//! files. Also the supervisor's side of `--listen` ([`serve_remote`]).

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment::{
    AttemptOutcome, Experiment, PlannedTrial, ProgressObserver, ResultsStore, SessionTotals, TrialExecutor,
    supervise,
};
use explore::experiment_remote::{
    LeaseGrant, LeaseReply, RemoteKeys, RemoteOptions, RemoteWorkers, ReportedOutcome, ResultReply,
    ResultReport, TRIAL_FILES_LIMIT_BYTES, TrialFile, discover, experiment_id, request_lease, send_result,
    validate_worker_id,
};
use explore::transport::{SessionOptions, open_session};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;
use zenoh::Session;

use crate::deploy_cmd::DeployMode;
use crate::experiment_cmd::ChildTrials;

/// Slots the supervisor keeps for remote workers (threads waiting for a worker's request).
const REMOTE_SLOTS: usize = 256;
/// How long the supervisor keeps answering "done" after the last result.
const DONE_LINGER: Duration = Duration::from_millis(2500);
/// How long a worker waits for the supervisor to acknowledge one result, and how often it tries.
const RESULT_TIMEOUT: Duration = Duration::from_secs(10);
const RESULT_TRIES: u32 = 5;

#[derive(Args)]
pub struct WorkerArgs {
    /// The supervisor's Zenoh endpoint (its `explore experiment --listen`), e.g. tcp/HOST:7447
    #[arg(long)]
    pub connect: Option<String>,
    /// Trials run in parallel [default: the number of cores]
    #[arg(long)]
    pub slots: Option<usize>,
    /// Working directory: DIR/<experiment>-<id>/experiment.toml and trials/<index>/ [default: runs/worker]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Zenoh configuration file (JSON5); --connect overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// This worker's name in the supervisor's books and log [default: <host>-<pid>]
    #[arg(long)]
    pub id: Option<String>,
    /// Serve only the experiment whose file's SHA-256 starts with this
    #[arg(long)]
    pub experiment_sha256: Option<String>,
    /// Seconds to wait for a supervisor, at start and when it stops answering, before giving up
    #[arg(long, default_value_t = 60.0)]
    pub patience_s: f64,
}

fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_else(|_| "worker".into());
    let name: String =
        raw.trim().chars().filter(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')).collect();
    if name.is_empty() { "worker".into() } else { name }
}

pub fn worker(args: WorkerArgs) -> Result<()> {
    if args.connect.is_none() && args.zenoh_config.is_none() {
        bail!("--connect tcp/HOST:PORT (the supervisor's --listen endpoint) or --zenoh-config is required");
    }
    let slots = match args.slots {
        Some(0) => bail!("--slots must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if !(args.patience_s.is_finite() && args.patience_s > 0.0) {
        bail!("--patience-s must be a positive number of seconds, not {}", args.patience_s);
    }
    let id = args.id.clone().unwrap_or_else(|| format!("{}-{}", host_name(), std::process::id()));
    validate_worker_id(&id)?;
    let options = SessionOptions {
        connect: args.connect.iter().cloned().collect(),
        config_file: args.zenoh_config.clone(),
        ..SessionOptions::default()
    };
    options.zenoh_config()?;
    let runtime = explore::transport::zenoh_runtime().context("starting the tokio runtime")?;
    let result = runtime.block_on(run_worker(&args, options, id, slots));
    runtime.shutdown_timeout(Duration::from_secs(2));
    result
}

/// Opens the session, retrying until `patience` (a worker may start before its supervisor).
async fn open_patiently(options: &SessionOptions, patience: Duration) -> Result<Session> {
    let started = Instant::now();
    loop {
        match open_session(options).await {
            Ok(s) => return Ok(s),
            Err(e) if started.elapsed() >= patience => {
                return Err(e)
                    .with_context(|| format!("no supervisor within {:.0} s", patience.as_secs_f64()));
            }
            Err(e) => {
                tracing::info!(error = %e, "cannot reach the supervisor yet");
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
        }
    }
}

/// The experiment as the supervisor serves it, written to `dir` and resolved here.
fn local_copy(
    out: &Path,
    offer: &explore::experiment_remote::ExperimentOffer,
) -> Result<(PathBuf, Experiment)> {
    let dir = out.join(format!("{}-{}", offer.name, experiment_id(&offer.sha256)));
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    let path = dir.join("experiment.toml");
    let tmp = dir.join(".experiment.toml.tmp");
    std::fs::write(&tmp, &offer.file_bytes)
        .and_then(|_| std::fs::rename(&tmp, &path))
        .with_context(|| path.display().to_string())?;
    let path = std::fs::canonicalize(&path).unwrap_or(path);
    let experiment = Experiment::load(&path).with_context(|| {
        format!("the supervisor's experiment {} does not resolve on this worker", offer.name)
    })?;
    if experiment.sha256 != offer.sha256 || experiment.trials.len() as u64 != offer.trials {
        bail!(
            "the supervisor's experiment {} (sha256 {}, {} trials) resolves here as sha256 {} with {} trials",
            offer.name,
            offer.sha256,
            offer.trials,
            experiment.sha256,
            experiment.trials.len()
        );
    }
    Ok((path, experiment))
}

struct Worker {
    session: Session,
    keys: RemoteKeys,
    id: String,
    experiment: Experiment,
    trials: Arc<ChildTrials>,
    patience: Duration,
    stop: CancellationToken,
}

async fn run_worker(args: &WorkerArgs, options: SessionOptions, id: String, slots: usize) -> Result<()> {
    let patience = Duration::from_secs_f64(args.patience_s);
    let session = open_patiently(&options, patience).await?;
    let offer = discover(&session, args.experiment_sha256.as_deref(), patience).await?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs/worker"));
    let (file, experiment) = local_copy(&out, &offer)?;
    let keys = RemoteKeys::new(&experiment.sha256);
    let token_key = keys.worker_token(&id);
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(|e| anyhow::anyhow!("declaring the liveliness token {token_key}: {e}"))?;
    tell!(
        "worker {id}: experiment {} ({} trials, sha256 {}), {slots} slots, files in {}",
        experiment.name,
        experiment.trials.len(),
        &experiment.sha256[..16],
        file.parent().map_or(String::new(), |p| p.display().to_string())
    );
    let trials = Arc::new(ChildTrials {
        exe: std::env::current_exe().context("locating the explore binary")?,
        experiment: file.clone(),
        sha256: experiment.sha256.clone(),
        out: file.parent().map(Path::to_path_buf).unwrap_or_default(),
        time_limit: Duration::from_secs_f64(experiment.time_limit_s),
        deploy: DeployMode::InProcess,
    });
    let stop = CancellationToken::new();
    let w =
        Arc::new(Worker { session, keys, id: id.clone(), experiment, trials, patience, stop: stop.clone() });
    let signal = {
        let stop = stop.clone();
        tokio::spawn(async move {
            tokio::select! {
                _ = stop.cancelled() => false,
                r = tokio::signal::ctrl_c() => { stop.cancel(); r.is_ok() }
            }
        })
    };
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
                first_error.get_or_insert(anyhow::anyhow!("a slot task failed: {e}"));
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
        None if interrupted => bail!("interrupted after {ran} attempts"),
        None => {
            tell!("worker {id}: the experiment is done; ran {ran} attempts");
            Ok(())
        }
    }
}

/// One slot: asks for a trial, runs it, reports, until the supervisor says done. Returns the
/// number of attempts it ran.
async fn run_slot(w: Arc<Worker>, slot: usize) -> Result<usize> {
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
            Ok(Some(LeaseReply::Refused { reason })) => bail!("the supervisor refused this worker: {reason}"),
            Ok(None) | Err(_) => {
                if let Err(e) = &reply {
                    tracing::warn!(error = %e, "lease request failed");
                }
                let since = *unanswered_since.get_or_insert_with(Instant::now);
                if since.elapsed() >= w.patience {
                    bail!(
                        "the supervisor has not answered for {:.0} s (it stopped, or the network is down)",
                        since.elapsed().as_secs_f64()
                    );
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
fn trial_files(dir: &Path) -> Vec<TrialFile> {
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

async fn run_lease(w: &Arc<Worker>, slot: usize, grant: LeaseGrant) {
    let index = grant.index as usize;
    tell!(
        "worker {}: slot {slot}: lease {} trial {index} ({}) attempt {}",
        w.id,
        grant.lease_id,
        grant.key,
        grant.attempt
    );
    let trial: Option<PlannedTrial> = w.experiment.trials.get(index).filter(|t| t.key == grant.key).cloned();
    let outcome = match trial {
        None => AttemptOutcome::Failed {
            reason: format!("trial {index} ({}) is not trial {index} of the worker's copy", grant.key),
        },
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
            joined
                .unwrap_or_else(|e| AttemptOutcome::Failed { reason: format!("the trial task failed: {e}") })
        }
    };
    if w.stop.is_cancelled() {
        return;
    }
    let dir = w.trials.out.join("trials").join(index.to_string());
    let (outcome, files) = match outcome {
        AttemptOutcome::Finished(line) => match serde_json::to_string(&line) {
            Ok(result_json) => (ReportedOutcome::Finished { result_json }, trial_files(&dir)),
            Err(e) => (ReportedOutcome::Failed { reason: format!("cannot encode the result: {e}") }, vec![]),
        },
        AttemptOutcome::Failed { reason } => (ReportedOutcome::Failed { reason }, vec![]),
    };
    let what = match &outcome {
        ReportedOutcome::Finished { .. } => "ok".to_string(),
        ReportedOutcome::Failed { reason } => format!("failed: {reason}"),
    };
    let report = ResultReport {
        lease_id: grant.lease_id,
        worker: w.id.clone(),
        index: grant.index,
        attempt: grant.attempt,
        outcome,
        files,
    };
    for attempt in 1..=RESULT_TRIES {
        match send_result(&w.session, &w.keys, &report, RESULT_TIMEOUT).await {
            Ok(Some(ResultReply::Accepted)) => {
                tell!("worker {}: slot {slot}: trial {index} {what}; result accepted", w.id);
                return;
            }
            Ok(Some(ResultReply::Rejected { reason })) => {
                tell!("worker {}: slot {slot}: trial {index} {what}; result rejected: {reason}", w.id);
                return;
            }
            Ok(None) => tracing::warn!(trial = index, attempt, "no acknowledgement of the result"),
            Err(e) => tracing::warn!(trial = index, attempt, error = %e, "sending the result failed"),
        }
        if w.stop.is_cancelled() {
            return;
        }
    }
    tell!("worker {}: slot {slot}: trial {index}: the supervisor did not take the result", w.id);
}

/// What the supervisor's `--listen` needs from `explore experiment`'s arguments.
pub struct ServeArgs<'a> {
    pub file: &'a Path,
    pub listen: Option<&'a str>,
    pub zenoh_config: Option<&'a Path>,
    pub out: &'a Path,
}

/// The supervisor's Zenoh options from `--listen` and `--zenoh-config`.
fn listen_options(listen: Option<&str>, zenoh_config: Option<&Path>) -> SessionOptions {
    SessionOptions {
        listen: listen.iter().map(|s| s.to_string()).collect(),
        config_file: zenoh_config.map(Path::to_path_buf),
        ..SessionOptions::default()
    }
}

/// Checks `--listen` and `--zenoh-config` before anything is written.
pub fn check_endpoints(listen: Option<&str>, zenoh_config: Option<&Path>) -> Result<()> {
    listen_options(listen, zenoh_config).zenoh_config()?;
    Ok(())
}

/// Runs `supervise` with remote workers (and the local slots, if any) as its executor.
pub fn serve_remote(
    args: ServeArgs<'_>,
    experiment: &Experiment,
    local: Option<(Box<dyn TrialExecutor + Send>, usize)>,
    store: &mut ResultsStore,
    observer: &mut dyn ProgressObserver,
) -> Result<SessionTotals> {
    let file_bytes = std::fs::read(args.file).with_context(|| args.file.display().to_string())?;
    let session = listen_options(args.listen, args.zenoh_config);
    let described = session.describe();
    let local_slots = local.as_ref().map_or(0, |l| l.1);
    let options = RemoteOptions { session, file_bytes, out: args.out.to_path_buf() };
    let remote = RemoteWorkers::start(experiment, options, local)
        .with_context(|| format!("serving remote workers ({described})"))?;
    tell!(
        "serving remote workers on {described} (explore worker --connect ...); experiment key {}",
        remote.keys().root()
    );
    let totals = supervise(experiment, store, &remote, local_slots + REMOTE_SLOTS, observer);
    let stats = remote.shutdown(DONE_LINGER);
    tell!(
        "remote workers: {} joined, {} lost; {} leases granted, {} given up; {} results rejected",
        stats.workers_seen,
        stats.workers_lost,
        stats.leases_granted,
        stats.leases_lost,
        stats.results_rejected
    );
    Ok(totals?)
}
