//! The supervisor's side: serves the experiment to remote workers, hands out leases as a
//! [`TrialExecutor`] (optionally together with local slots), and turns a worker's loss or a
//! lease past its time limit into a failed attempt.

use super::lease_book::{ActiveLease, Delivered, Shared};
use super::serving_tasks::serve;
use super::trial_files::store_files;
use super::wire::{ExperimentOffer, LeaseGrant, ReportedOutcome, ResultReport};
use super::{LEASE_GRACE, RemoteError, RemoteKeys};
use crate::experiment::{
    AttemptFailure, AttemptOutcome, Experiment, PlannedTrial, TRIAL_CONFIG_FILE, TRIAL_RESULT_FILE,
    TrialExecutor, TrialResultLine, reproduce_command,
};
use crate::transport::SessionOptions;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use zenoh::Session;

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
    /// Workers whose token went away while they held a lease.
    pub workers_lost: usize,
    /// Workers whose token went away while they held none (after the end, or between trials).
    pub workers_left: usize,
    pub leases_granted: u64,
    /// Leases given up: their worker was lost or they ran past the time limit.
    pub leases_lost: u64,
    /// Result reports for a lease that was not under way on the sending worker.
    pub results_rejected: u64,
    /// Reports of a lost worker's lease that came before its trial was handed to anyone else,
    /// taken as that trial's result.
    pub late_results_accepted: u64,
}

/// Where [`RemoteWorkers::grant`] put an attempt.
enum Placed {
    /// On a local slot, which is now taken.
    Local,
    /// Leased to a remote worker.
    Remote { lease_id: u64, worker: String },
    /// Nowhere: a lost worker's late report of the trial came instead.
    Late(ResultReport),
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
    /// The session's listen endpoints as bound.
    listening: Vec<String>,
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
        let (session, listening, tasks) =
            runtime.block_on(serve(&options.session, &keys, offer, &shared, &stop))?;
        Ok(Self {
            shared,
            local,
            keys,
            out: options.out,
            lease_limit: Duration::from_secs_f64(experiment.time_limit_s) + LEASE_GRACE,
            stop,
            tasks,
            session: Some(session),
            listening,
            runtime: Some(runtime),
        })
    }

    pub fn keys(&self) -> &RemoteKeys {
        &self.keys
    }

    /// The endpoints workers connect to: the session's listen endpoints, with the port the
    /// system picked for a port 0.
    pub fn listening(&self) -> &[String] {
        &self.listening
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
    ) -> Result<Placed, AttemptOutcome> {
        let mut s = self.shared.lock();
        loop {
            if cancel.load(Ordering::SeqCst) {
                return Err(failed(AttemptFailure::Cancelled));
            }
            if let Some(report) = s.late.remove(&trial.index) {
                return Ok(Placed::Late(report));
            }
            if self.local.is_some() && s.local_free > 0 {
                s.local_free -= 1;
                s.running_locally.insert(trial.index);
                return Ok(Placed::Local);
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
                    return Ok(Placed::Remote { lease_id, worker });
                }
            }
            s = self.shared.wait(s);
        }
    }

    /// Waits for lease `lease_id`'s outcome, its worker's loss, its time limit or `cancel`.
    fn await_lease(
        &self,
        lease_id: u64,
        worker: &str,
        cancel: &AtomicBool,
    ) -> Result<ResultReport, LeaseEnded> {
        let deadline = Instant::now() + self.lease_limit;
        let mut s = self.shared.lock();
        loop {
            let delivered = s.leases.get_mut(&lease_id).and_then(|l| l.delivered.take());
            let ended = match delivered {
                Some(Delivered::Report(r)) => Some(Ok(r)),
                Some(Delivered::Lost) => Some(Err(LeaseEnded::WorkerLost { worker: worker.to_string() })),
                None if cancel.load(Ordering::SeqCst) => Some(Err(LeaseEnded::Cancelled)),
                None if Instant::now() >= deadline => Some(Err(LeaseEnded::NoReport {
                    worker: worker.to_string(),
                    limit_s: self.lease_limit.as_secs_f64(),
                })),
                None => None,
            };
            if let Some(ended) = ended {
                let lease = s.leases.remove(&lease_id);
                if ended.is_err() {
                    s.stats.leases_lost += 1;
                }
                if let (Err(LeaseEnded::WorkerLost { .. }), Some(lease)) = (&ended, lease) {
                    s.orphans.insert(lease_id, lease);
                }
                return ended;
            }
            s = self.shared.wait_until(s, deadline);
        }
    }

    /// A worker's report as the supervisor records it: its files in `out/trials/<index>/`.
    fn outcome_of(&self, trial: &PlannedTrial, report: ResultReport) -> AttemptOutcome {
        let worker = report.worker;
        let json = match report.outcome {
            ReportedOutcome::Failed { reason } => return failed(AttemptFailure::OnWorker { worker, reason }),
            ReportedOutcome::Finished { result_json } => result_json,
        };
        let mut line: TrialResultLine = match serde_json::from_str(&json) {
            Ok(l) => l,
            Err(e) => {
                return failed(AttemptFailure::BadReport { worker, message: e.to_string() });
            }
        };
        let rel = crate::experiment::RunDir::trial_relative(trial.index);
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

/// Why a lease ended without a report.
#[derive(Debug, Clone, PartialEq)]
enum LeaseEnded {
    WorkerLost { worker: String },
    Cancelled,
    NoReport { worker: String, limit_s: f64 },
}

impl From<LeaseEnded> for AttemptFailure {
    fn from(ended: LeaseEnded) -> Self {
        match ended {
            LeaseEnded::WorkerLost { worker } => AttemptFailure::WorkerLost { worker },
            LeaseEnded::Cancelled => AttemptFailure::Cancelled,
            LeaseEnded::NoReport { worker, limit_s } => {
                AttemptFailure::NoReport { worker, limit_s, grace_s: LEASE_GRACE.as_secs() }
            }
        }
    }
}

fn failed(failure: AttemptFailure) -> AttemptOutcome {
    AttemptOutcome::Failed(failure)
}

impl TrialExecutor for RemoteWorkers {
    fn wake(&self) {
        // Under the lock: a slot that has just seen `cancel` unset is already waiting, or will
        // see it set.
        let _s = self.shared.lock();
        self.shared.changed.notify_all();
    }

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
            // A smaller reservation can make another slot ready.
            self.shared.changed.notify_all();
        }
        match self.grant(trial, attempt, cancel) {
            Err(outcome) => outcome,
            Ok(Placed::Local) => {
                let local = self.local.as_deref().expect("a local slot is only taken with a local executor");
                let outcome = local.run_attempt(trial, attempt, cancel);
                {
                    let mut s = self.shared.lock();
                    s.local_free += 1;
                    s.running_locally.remove(&trial.index);
                }
                self.shared.changed.notify_all();
                outcome
            }
            Ok(Placed::Late(report)) => self.outcome_of(trial, report),
            Ok(Placed::Remote { lease_id, worker }) => match self.await_lease(lease_id, &worker, cancel) {
                Ok(report) => self.outcome_of(trial, report),
                Err(ended) => failed(ended.into()),
            },
        }
    }
}

impl Drop for RemoteWorkers {
    fn drop(&mut self) {
        self.stop_serving(Duration::ZERO);
    }
}
