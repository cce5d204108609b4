//! The supervisor's side: serves the experiment to remote workers, hands out leases as a
//! [`TrialExecutor`] (optionally together with local slots), and turns a worker's loss or a
//! lease past its time limit into a failed attempt.

use super::error::zenoh_err;
use super::wire::{
    self, ExperimentOffer, LeaseGrant, LeaseReply, LeaseRequest, ReportedOutcome, ResultReply, ResultReport,
    TrialFile,
};
use super::{LEASE_GRACE, LEASE_HOLD, RemoteError, RemoteKeys};
use crate::experiment::{
    AttemptOutcome, Experiment, PlannedTrial, TRIAL_CONFIG_FILE, TRIAL_RESULT_FILE, TrialExecutor,
    TrialResultLine, reproduce_command,
};
use crate::transport::{SessionOptions, open_session};
use std::collections::{HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::oneshot;
use tokio::task::{JoinHandle, JoinSet};
use tokio_util::sync::CancellationToken;
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};

/// How often a waiting slot looks at cancellation and deadlines.
const SLOT_POLL: Duration = Duration::from_millis(100);
/// Lease requests held at once; past it, requests are answered "wait" at once.
const MAX_HELD_REQUESTS: usize = 1024;
/// How long shutting down waits for the serving tasks and the session.
const STOP_TIMEOUT: Duration = Duration::from_secs(3);

/// How the supervisor serves remote workers.
#[derive(Debug, Clone)]
pub struct RemoteOptions {
    /// Its Zenoh session (typically `listen: ["tcp/0.0.0.0:7447"]`).
    pub session: SessionOptions,
    /// The experiment file's bytes, served to workers (their SHA-256 must be the experiment's).
    pub file_bytes: Vec<u8>,
    /// The run's output directory: a remote trial's files go to `out/trials/<index>/`.
    pub out: PathBuf,
}

/// What happened with remote workers so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RemoteStats {
    /// Distinct workers whose liveliness token appeared.
    pub workers_seen: usize,
    /// Workers whose token went away.
    pub workers_lost: usize,
    pub leases_granted: u64,
    /// Leases given up: their worker was lost or they ran past the time limit.
    pub leases_lost: u64,
    /// Result reports for a lease that was not under way on the sending worker.
    pub results_rejected: u64,
}

struct Want {
    id: u64,
    worker: String,
    tx: oneshot::Sender<LeaseGrant>,
}

enum Delivered {
    Report(ResultReport),
    Lost(String),
}

struct ActiveLease {
    worker: String,
    index: usize,
    attempt: u32,
    delivered: Option<Delivered>,
}

#[derive(Default)]
struct State {
    wants: VecDeque<Want>,
    next_want: u64,
    /// Slots that passed `wait_ready` and have not yet started their attempt.
    reserved: usize,
    local_free: usize,
    alive: HashSet<String>,
    seen: HashSet<String>,
    leases: HashMap<u64, ActiveLease>,
    next_lease: u64,
    done: bool,
    stats: RemoteStats,
}

#[derive(Default)]
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn wait<'a>(&self, guard: MutexGuard<'a, State>) -> MutexGuard<'a, State> {
        self.changed.wait_timeout(guard, SLOT_POLL).unwrap_or_else(|p| p.into_inner()).0
    }

    /// A worker's request for a trial: held until a slot grants it a lease or [`LEASE_HOLD`].
    async fn want(&self, worker: String) -> LeaseReply {
        let (tx, mut rx) = oneshot::channel();
        let id = {
            let mut s = self.lock();
            if s.done {
                return LeaseReply::Done;
            }
            if !s.alive.contains(&worker) {
                // Its liveliness token has not arrived yet: only workers whose loss we would see
                // get leases.
                return LeaseReply::Wait { retry_after_ms: 100 };
            }
            let id = s.next_want;
            s.next_want += 1;
            s.wants.push_back(Want { id, worker, tx });
            self.changed.notify_all();
            id
        };
        let done_or_wait =
            |s: &State| if s.done { LeaseReply::Done } else { LeaseReply::Wait { retry_after_ms: 0 } };
        match tokio::time::timeout(LEASE_HOLD, &mut rx).await {
            Ok(Ok(grant)) => LeaseReply::Granted(grant),
            Ok(Err(_)) => done_or_wait(&self.lock()),
            Err(_) => {
                let withdrawn = {
                    let mut s = self.lock();
                    let pos = s.wants.iter().position(|w| w.id == id);
                    pos.map(|p| {
                        s.wants.remove(p);
                        done_or_wait(&s)
                    })
                };
                if let Some(answer) = withdrawn {
                    return answer;
                }
                // A slot took the request just now: its grant is already in the channel.
                match rx.await {
                    Ok(grant) => LeaseReply::Granted(grant),
                    Err(_) => done_or_wait(&self.lock()),
                }
            }
        }
    }

    /// A worker's report: accepted only for a lease under way on that worker.
    fn deliver(&self, report: ResultReport) -> ResultReply {
        let mut s = self.lock();
        let reason = match s.leases.get(&report.lease_id) {
            None => Some(format!("lease {} is not under way", report.lease_id)),
            Some(l) if l.worker != report.worker => Some(format!(
                "lease {} was given to worker {}, not {}",
                report.lease_id, l.worker, report.worker
            )),
            Some(l) if l.index as u64 != report.index || l.attempt != report.attempt => Some(format!(
                "lease {} is trial {} attempt {}, not trial {} attempt {}",
                report.lease_id, l.index, l.attempt, report.index, report.attempt
            )),
            Some(l) if l.delivered.is_some() => Some(format!("lease {} has already ended", report.lease_id)),
            Some(_) => None,
        };
        match reason {
            None => {
                if let Some(l) = s.leases.get_mut(&report.lease_id) {
                    l.delivered = Some(Delivered::Report(report));
                }
                self.changed.notify_all();
                ResultReply::Accepted
            }
            Some(reason) => {
                s.stats.results_rejected += 1;
                tracing::warn!(
                    worker = %report.worker,
                    lease = report.lease_id,
                    trial = report.index,
                    attempt = report.attempt,
                    %reason,
                    "rejected a result for a trial the worker was not given"
                );
                ResultReply::Rejected { reason }
            }
        }
    }

    fn token(&self, worker: String, alive: bool) {
        let mut s = self.lock();
        if alive {
            if s.seen.insert(worker.clone()) {
                s.stats.workers_seen += 1;
            }
            s.alive.insert(worker);
        } else if s.alive.remove(&worker) {
            s.stats.workers_lost += 1;
            s.wants.retain(|w| w.worker != worker);
            let reason = format!("worker {worker} was lost (its liveliness token went away)");
            for l in s.leases.values_mut().filter(|l| l.worker == worker && l.delivered.is_none()) {
                l.delivered = Some(Delivered::Lost(reason.clone()));
            }
        }
        self.changed.notify_all();
    }
}

/// The supervisor's remote workers: a Zenoh session serving the experiment, and a
/// [`TrialExecutor`] that hands each attempt to a local slot (if any is free) or to the next
/// remote worker that asks for one. Stop it with [`Self::shutdown`] (dropping it stops it too,
/// without lingering).
pub struct RemoteWorkers {
    shared: Arc<Shared>,
    local: Option<Box<dyn TrialExecutor + Send>>,
    keys: RemoteKeys,
    out: PathBuf,
    lease_limit: Duration,
    stop: CancellationToken,
    tasks: Vec<JoinHandle<()>>,
    session: Option<Session>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl RemoteWorkers {
    /// Opens the session and starts serving `experiment`. With `local`, attempts also run on
    /// that executor, at most `local.1` at a time. An endpoint that cannot be listened on or an
    /// invalid configuration is an error here.
    pub fn start(
        experiment: &Experiment,
        options: RemoteOptions,
        local: Option<(Box<dyn TrialExecutor + Send>, usize)>,
    ) -> Result<Self, RemoteError> {
        let actual = crate::experiment::sha256_hex(&options.file_bytes);
        if actual != experiment.sha256 {
            return Err(RemoteError::Payload {
                key: "experiment file".into(),
                message: format!(
                    "its bytes hash to {actual}, the experiment was loaded as {}",
                    experiment.sha256
                ),
            });
        }
        let keys = RemoteKeys::new(&experiment.sha256);
        let offer = ExperimentOffer {
            name: experiment.name.clone(),
            sha256: experiment.sha256.clone(),
            file_bytes: options.file_bytes.clone(),
            trials: experiment.trials.len() as u64,
            time_limit_s: experiment.time_limit_s,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("explore-remote")
            .enable_all()
            .build()
            .map_err(|e| RemoteError::Runtime(e.to_string()))?;
        let shared = Arc::new(Shared::default());
        let (local, local_slots) = match local {
            Some((e, n)) => (Some(e), n),
            None => (None, 0),
        };
        {
            let mut s = shared.lock();
            s.local_free = if local.is_some() { local_slots } else { 0 };
            // Lease ids differ between sessions, so a report from before a restart of the
            // supervisor (`--resume`) matches no lease of this one.
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
            s.next_lease = now.map_or(0, |d| d.as_micros() as u64) << 8;
        }
        let stop = CancellationToken::new();
        let (session, tasks) = runtime.block_on(serve(&options.session, &keys, offer, &shared, &stop))?;
        Ok(Self {
            shared,
            local,
            keys,
            out: options.out,
            lease_limit: Duration::from_secs_f64(experiment.time_limit_s) + LEASE_GRACE,
            stop,
            tasks,
            session: Some(session),
            runtime: Some(runtime),
        })
    }

    pub fn keys(&self) -> &RemoteKeys {
        &self.keys
    }

    pub fn stats(&self) -> RemoteStats {
        self.shared.lock().stats
    }

    /// Remote workers connected now.
    pub fn workers_alive(&self) -> usize {
        self.shared.lock().alive.len()
    }

    /// Tells every worker that asks during `linger` that the experiment is done, then closes the
    /// session. Returns the final counts.
    pub fn shutdown(mut self, linger: Duration) -> RemoteStats {
        self.stop_serving(linger);
        self.stats()
    }

    fn stop_serving(&mut self, linger: Duration) {
        let Some(runtime) = self.runtime.take() else { return };
        {
            let mut s = self.shared.lock();
            s.done = true;
            // Dropping the held requests' senders answers them "done".
            s.wants.clear();
            self.shared.changed.notify_all();
        }
        std::thread::sleep(linger);
        self.stop.cancel();
        let tasks = std::mem::take(&mut self.tasks);
        let session = self.session.take();
        runtime.block_on(async move {
            for t in tasks {
                let _ = tokio::time::timeout(STOP_TIMEOUT, t).await;
            }
            if let Some(session) = session {
                let _ = tokio::time::timeout(STOP_TIMEOUT, session.close()).await;
            }
        });
        runtime.shutdown_timeout(STOP_TIMEOUT);
    }

    /// Hands the attempt to the next remote worker that asks; `Err` when cancelled first, `Ok(None)`
    /// when a local slot became free first.
    fn grant(
        &self,
        trial: &PlannedTrial,
        attempt: u32,
        cancel: &AtomicBool,
    ) -> Result<Option<(u64, String)>, AttemptOutcome> {
        let mut s = self.shared.lock();
        loop {
            if cancel.load(Ordering::SeqCst) {
                return Err(failed("cancelled"));
            }
            if self.local.is_some() && s.local_free > 0 {
                s.local_free -= 1;
                return Ok(None);
            }
            while let Some(want) = s.wants.pop_front() {
                if !s.alive.contains(&want.worker) {
                    continue;
                }
                let lease_id = s.next_lease;
                let grant = LeaseGrant {
                    lease_id,
                    index: trial.index as u64,
                    key: trial.key.clone(),
                    attempt,
                    time_limit_s: self.lease_limit.saturating_sub(LEASE_GRACE).as_secs_f64(),
                };
                if want.tx.send(grant).is_ok() {
                    s.next_lease += 1;
                    s.stats.leases_granted += 1;
                    let worker = want.worker;
                    let active =
                        ActiveLease { worker: worker.clone(), index: trial.index, attempt, delivered: None };
                    s.leases.insert(lease_id, active);
                    return Ok(Some((lease_id, worker)));
                }
            }
            s = self.shared.wait(s);
        }
    }

    /// Waits for lease `lease_id`'s outcome, its worker's loss, its time limit or `cancel`.
    fn await_lease(&self, lease_id: u64, worker: &str, cancel: &AtomicBool) -> Result<ResultReport, String> {
        let deadline = Instant::now() + self.lease_limit;
        let mut s = self.shared.lock();
        loop {
            let delivered = s.leases.get_mut(&lease_id).and_then(|l| l.delivered.take());
            let ended = match delivered {
                Some(Delivered::Report(r)) => Some(Ok(r)),
                Some(Delivered::Lost(reason)) => Some(Err(reason)),
                None if cancel.load(Ordering::SeqCst) => Some(Err("cancelled".to_string())),
                None if Instant::now() >= deadline => Some(Err(format!(
                    "worker {worker} did not report within {:.0} s (the time limit and {} s grace)",
                    self.lease_limit.as_secs_f64(),
                    LEASE_GRACE.as_secs()
                ))),
                None => None,
            };
            if let Some(ended) = ended {
                s.leases.remove(&lease_id);
                if ended.is_err() {
                    s.stats.leases_lost += 1;
                }
                return ended;
            }
            s = self.shared.wait(s);
        }
    }

    /// A worker's report as the supervisor records it: its files in `out/trials/<index>/`.
    fn outcome_of(&self, trial: &PlannedTrial, report: ResultReport) -> AttemptOutcome {
        let worker = report.worker;
        let json = match report.outcome {
            ReportedOutcome::Failed { reason } => return failed(format!("on worker {worker}: {reason}")),
            ReportedOutcome::Finished { result_json } => result_json,
        };
        let mut line: TrialResultLine = match serde_json::from_str(&json) {
            Ok(l) => l,
            Err(e) => {
                return failed(format!("worker {worker} sent a result that is not a trial result: {e}"));
            }
        };
        let rel = format!("trials/{}", trial.index);
        let dir = self.out.join(&rel);
        match store_files(&dir, &report.files) {
            Ok(has_config) => {
                line.trial_dir = Some(rel);
                if has_config {
                    let abs = std::fs::canonicalize(&dir).unwrap_or(dir.clone());
                    line.reproduce = reproduce_command(trial, Some(&abs.join(TRIAL_CONFIG_FILE)));
                }
                if let Ok(text) = serde_json::to_string_pretty(&line) {
                    let _ = crate::output::write_atomically(
                        &dir,
                        TRIAL_RESULT_FILE,
                        format!("{text}\n").as_bytes(),
                    );
                }
            }
            Err(e) => {
                tracing::warn!(trial = trial.index, %worker, error = %e, "cannot store the trial's files")
            }
        }
        AttemptOutcome::Finished(Box::new(line))
    }
}

fn failed(reason: impl Into<String>) -> AttemptOutcome {
    AttemptOutcome::Failed { reason: reason.into() }
}

/// Writes a remote trial's files into `dir` (plain names only; `result.json` is written by the
/// caller); whether `trial.toml` was among them.
fn store_files(dir: &Path, files: &[TrialFile]) -> Result<bool, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut has_config = false;
    for f in files {
        let plain = !f.name.is_empty()
            && !f.name.starts_with('.')
            && f.name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if !plain || f.name == TRIAL_RESULT_FILE {
            continue;
        }
        crate::output::write_atomically(dir, &f.name, &f.bytes).map_err(|e| e.to_string())?;
        has_config |= f.name == TRIAL_CONFIG_FILE;
    }
    Ok(has_config)
}

impl TrialExecutor for RemoteWorkers {
    fn wait_ready(&self, cancel: &AtomicBool) -> bool {
        let mut s = self.shared.lock();
        loop {
            if cancel.load(Ordering::SeqCst) {
                return false;
            }
            let remote = s.wants.iter().filter(|w| s.alive.contains(&w.worker)).count();
            let local = if self.local.is_some() { s.local_free } else { 0 };
            if remote + local > s.reserved {
                s.reserved += 1;
                return true;
            }
            s = self.shared.wait(s);
        }
    }

    fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool) -> AttemptOutcome {
        {
            let mut s = self.shared.lock();
            s.reserved = s.reserved.saturating_sub(1);
        }
        match self.grant(trial, attempt, cancel) {
            Err(outcome) => outcome,
            Ok(None) => {
                let local = self.local.as_deref().expect("a local slot is only taken with a local executor");
                let outcome = local.run_attempt(trial, attempt, cancel);
                self.shared.lock().local_free += 1;
                self.shared.changed.notify_all();
                outcome
            }
            Ok(Some((lease_id, worker))) => match self.await_lease(lease_id, &worker, cancel) {
                Ok(report) => self.outcome_of(trial, report),
                Err(reason) => failed(reason),
            },
        }
    }
}

impl Drop for RemoteWorkers {
    fn drop(&mut self) {
        self.stop_serving(Duration::ZERO);
    }
}

/// Opens the session, declares the queryables, the workers' liveliness subscriber and the
/// supervisor's token, and spawns one task per input, each ending when `stop` fires.
async fn serve(
    options: &SessionOptions,
    keys: &RemoteKeys,
    offer: ExperimentOffer,
    shared: &Arc<Shared>,
    stop: &CancellationToken,
) -> Result<(Session, Vec<JoinHandle<()>>), RemoteError> {
    let session = open_session(options).await?;
    let queryable = |key: String| {
        let session = &session;
        async move { session.declare_queryable(key.clone()).await.map_err(zenoh_err("declare a queryable", &key)) }
    };
    let info = queryable(keys.info()).await?;
    let lease = queryable(keys.lease()).await?;
    let result = queryable(keys.result()).await?;
    let tokens_key = keys.all_worker_tokens();
    let tokens = session
        .liveliness()
        .declare_subscriber(tokens_key.clone())
        .history(true)
        .await
        .map_err(zenoh_err("declare a liveliness subscriber", &tokens_key))?;
    let token_key = keys.supervisor_token();
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(zenoh_err("declare a liveliness token", &token_key))?;
    let offer_bytes = wire::encode(&offer);
    let tasks = vec![
        tokio::spawn(serve_info(info, offer_bytes, stop.clone())),
        tokio::spawn(serve_leases(lease, shared.clone(), stop.clone())),
        tokio::spawn(serve_results(result, shared.clone(), stop.clone())),
        tokio::spawn(watch_workers(tokens, keys.clone(), shared.clone(), stop.clone(), token)),
    ];
    Ok((session, tasks))
}

async fn reply(query: &Query, bytes: Vec<u8>) {
    if let Err(e) = query.reply(query.key_expr().clone(), bytes).await {
        tracing::warn!(key = %query.key_expr(), error = %e, "reply failed");
    }
}

fn decode_query<T: wire::WireMessage>(query: &Query) -> Result<T, String> {
    let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
    wire::decode::<T>(&bytes)
}

async fn serve_info(q: Queryable<FifoChannelHandler<Query>>, offer: Vec<u8>, stop: CancellationToken) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                reply(&query, offer.clone()).await;
            }
        }
    }
}

async fn serve_leases(q: Queryable<FifoChannelHandler<Query>>, shared: Arc<Shared>, stop: CancellationToken) {
    let mut held = JoinSet::new();
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            Some(_) = held.join_next(), if !held.is_empty() => {}
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                let request = match decode_query::<LeaseRequest>(&query) {
                    Ok(r) => r,
                    Err(e) => {
                        tracing::warn!(error = %e, "bad lease request");
                        let _ = query.reply_err(e.into_bytes()).await;
                        continue;
                    }
                };
                if held.len() >= MAX_HELD_REQUESTS {
                    reply(&query, wire::encode(&LeaseReply::Wait { retry_after_ms: 500 })).await;
                    continue;
                }
                let shared = shared.clone();
                held.spawn(async move {
                    let answer = shared.want(request.worker).await;
                    reply(&query, wire::encode(&answer)).await;
                });
            }
        }
    }
    held.shutdown().await;
}

async fn serve_results(
    q: Queryable<FifoChannelHandler<Query>>,
    shared: Arc<Shared>,
    stop: CancellationToken,
) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = q.recv_async() => {
                let Ok(query) = r else { break };
                let answer = match decode_query::<ResultReport>(&query) {
                    Ok(report) => shared.deliver(report),
                    Err(e) => {
                        shared.lock().stats.results_rejected += 1;
                        tracing::warn!(error = %e, "rejected a result report that does not decode");
                        ResultReply::Rejected { reason: e }
                    }
                };
                reply(&query, wire::encode(&answer)).await;
            }
        }
    }
}

/// Follows the workers' liveliness tokens; holds the supervisor's own token until `stop`.
async fn watch_workers(
    sub: Subscriber<FifoChannelHandler<Sample>>,
    keys: RemoteKeys,
    shared: Arc<Shared>,
    stop: CancellationToken,
    token: zenoh::liveliness::LivelinessToken,
) {
    loop {
        tokio::select! {
            _ = stop.cancelled() => break,
            r = sub.recv_async() => {
                let Ok(sample) = r else { break };
                let Some(worker) = keys.worker_of(sample.key_expr().as_str()) else { continue };
                let alive = sample.kind() == SampleKind::Put;
                tracing::info!(%worker, alive, "remote worker");
                shared.token(worker, alive);
            }
        }
    }
    drop(token);
}
