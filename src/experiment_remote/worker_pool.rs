//! The supervisor's side: serves the experiment to remote workers, hands out leases as a
//! [`TrialExecutor`] (optionally together with local slots), and turns a worker's loss or a
//! lease past its time limit into a failed attempt.

use super::lease_book::{ActiveLease, Pending, Shared};
use super::serve::MAX_REMOTE_LEASES;
use super::serving_tasks::serve;
use super::trial_files::record_report;
use super::wire::{ExperimentOffer, LeaseGrant, ResultReport};
use super::{LEASE_GRACE, RemoteError, RemoteKeys};
use crate::experiment::{
    AttemptDone, AttemptFailure, AttemptOutcome, Experiment, PlannedTrial, TrialExecutor,
};
use crate::transport::SessionOptions;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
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

/// Where [`RemoteWorkers::grant`] put an attempt, with the attempt's [`AttemptDone`] unless its
/// lease holds it.
enum Placed {
    /// On a local slot, which is now taken.
    Local(AttemptDone),
    /// Leased to a remote worker; the lease holds `done`.
    Remote { lease_id: u64 },
    /// Nowhere: a lost worker's late report of the trial came instead.
    Late(ResultReport, AttemptDone),
    /// Nowhere: the supervisor is cancelling.
    Cancelled(AttemptDone),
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
            s.out = options.out.clone();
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

    /// Places the attempt: on a free local slot, with the next remote worker that asks (its
    /// lease then holds `done`), or nowhere when a lost worker's late report of the trial came
    /// instead or `cancel` was set first.
    fn grant(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool, done: AttemptDone) -> Placed {
        let mut s = self.shared.lock();
        loop {
            if cancel.load(Ordering::SeqCst) {
                return Placed::Cancelled(done);
            }
            if let Some(report) = s.late.remove(&trial.index) {
                return Placed::Late(report, done);
            }
            if self.local.is_some() && s.local_free > 0 {
                s.local_free -= 1;
                s.running_locally.insert(trial.index);
                return Placed::Local(done);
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
                    let pending = Some(Pending { done, trial: trial.clone() });
                    let active = ActiveLease { worker: want.worker, index: trial.index, attempt, pending };
                    s.leases.insert(lease_id, active);
                    return Placed::Remote { lease_id };
                }
            }
            s = self.shared.wait(s);
        }
    }

    /// Ends lease `lease_id` as a failed attempt once it runs past the lease limit (unless a
    /// report, its worker's loss or the end came first): a task on the serving runtime, stopped
    /// with the serving.
    fn watch_deadline(&self, lease_id: u64) {
        let Some(runtime) = &self.runtime else { return };
        let (shared, stop, limit) = (self.shared.clone(), self.stop.clone(), self.lease_limit);
        runtime.spawn(async move {
            tokio::select! {
                _ = stop.cancelled() => {}
                _ = tokio::time::sleep(limit) => shared.expire(lease_id, limit),
            }
        });
    }
}

fn failed(failure: AttemptFailure) -> AttemptOutcome {
    AttemptOutcome::Failed(failure)
}

impl TrialExecutor for RemoteWorkers {
    fn wake(&self) {
        // The supervisor is cancelling: leases under way end now, and slots waiting in
        // `wait_ready` or `grant` see `cancel` (under the lock: a slot that has just seen it
        // unset is already waiting, or will see it set).
        self.shared.cancel_all();
        let _s = self.shared.lock();
        self.shared.changed.notify_all();
    }

    fn wait_ready(&self, cancel: &AtomicBool) -> bool {
        let mut s = self.shared.lock();
        loop {
            if cancel.load(Ordering::SeqCst) {
                return false;
            }
            let remote = match s.leases.len() < MAX_REMOTE_LEASES {
                true => s.wants.iter().filter(|w| s.alive.contains(&w.worker)).count(),
                false => 0,
            };
            let local = if self.local.is_some() { s.local_free } else { 0 };
            if remote + local > s.reserved {
                s.reserved += 1;
                return true;
            }
            s = self.shared.wait(s);
        }
    }

    /// [`Self::start_attempt`], waiting for the outcome (its lease's end is bounded by the lease
    /// limit, and by the supervisor's cancel through [`Self::wake`]).
    fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool) -> AttemptOutcome {
        let (tx, rx) = std::sync::mpsc::channel();
        self.start_attempt(trial, attempt, cancel, AttemptDone::new(move |o| drop(tx.send(o))));
        rx.recv().unwrap_or(failed(AttemptFailure::Cancelled))
    }

    /// Returns as soon as the attempt is placed: a remote one's outcome comes later, from the
    /// lease book, and no thread waits for it. A local one runs here to its end.
    fn start_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool, done: AttemptDone) {
        {
            let mut s = self.shared.lock();
            s.reserved = s.reserved.saturating_sub(1);
            // A smaller reservation can make another slot ready.
            self.shared.changed.notify_all();
        }
        match self.grant(trial, attempt, cancel, done) {
            Placed::Cancelled(done) => done.finish(failed(AttemptFailure::Cancelled)),
            Placed::Local(done) => {
                let local = self.local.as_deref().expect("a local slot is only taken with a local executor");
                let outcome = local.run_attempt(trial, attempt, cancel);
                {
                    let mut s = self.shared.lock();
                    s.local_free += 1;
                    s.running_locally.remove(&trial.index);
                }
                self.shared.changed.notify_all();
                done.finish(outcome);
            }
            Placed::Late(report, done) => done.finish(record_report(&self.out, trial, report)),
            Placed::Remote { lease_id } => self.watch_deadline(lease_id),
        }
    }
}

impl Drop for RemoteWorkers {
    fn drop(&mut self) {
        self.stop_serving(Duration::ZERO);
    }
}
