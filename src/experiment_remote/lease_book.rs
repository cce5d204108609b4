//! The lease book: the supervisor's record of held lease requests, leases under way and their
//! outcomes, workers alive and slots free, shared between the serving tasks and the slots.

use super::wire::{LeaseGrant, LeaseReply, ResultReply, ResultReport};
use super::{LEASE_HOLD, RemoteStats};
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;
use tokio::sync::oneshot;

pub(super) struct Want {
    id: u64,
    pub(super) worker: String,
    pub(super) tx: oneshot::Sender<LeaseGrant>,
}

pub(super) enum Delivered {
    Report(ResultReport),
    /// Its worker's liveliness token went away.
    Lost,
}

pub(super) struct ActiveLease {
    pub(super) worker: String,
    pub(super) index: usize,
    pub(super) attempt: u32,
    pub(super) delivered: Option<Delivered>,
}

#[derive(Default)]
pub(super) struct State {
    pub(super) wants: VecDeque<Want>,
    next_want: u64,
    /// Slots that passed `wait_ready` and have not yet started their attempt.
    pub(super) reserved: usize,
    pub(super) local_free: usize,
    pub(super) alive: HashSet<String>,
    seen: HashSet<String>,
    pub(super) leases: HashMap<u64, ActiveLease>,
    pub(super) next_lease: u64,
    pub(super) done: bool,
    pub(super) stats: RemoteStats,
}

#[derive(Default)]
pub(super) struct Shared {
    state: Mutex<State>,
    pub(super) changed: Condvar,
}

impl Shared {
    pub(super) fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Waits for the next change of the state: every change that can let a waiting slot go on
    /// (a request, a result, a worker's loss, a slot freed, the end, the supervisor's cancel
    /// through [`crate::experiment::TrialExecutor::wake`]) notifies under the lock.
    pub(super) fn wait<'a>(&self, guard: MutexGuard<'a, State>) -> MutexGuard<'a, State> {
        self.changed.wait(guard).unwrap_or_else(|p| p.into_inner())
    }

    /// [`Self::wait`], or until `deadline`.
    pub(super) fn wait_until<'a>(
        &self,
        guard: MutexGuard<'a, State>,
        deadline: Instant,
    ) -> MutexGuard<'a, State> {
        let left = deadline.saturating_duration_since(Instant::now());
        self.changed.wait_timeout(guard, left).unwrap_or_else(|p| p.into_inner()).0
    }

    /// A worker's request for a trial: held until a slot grants it a lease or [`LEASE_HOLD`].
    pub(super) async fn want(&self, worker: String) -> LeaseReply {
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
    pub(super) fn deliver(&self, report: ResultReport) -> ResultReply {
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

    pub(super) fn token(&self, worker: String, alive: bool) {
        let mut s = self.lock();
        if alive {
            if s.seen.insert(worker.clone()) {
                s.stats.workers_seen += 1;
            }
            s.alive.insert(worker);
        } else if s.alive.remove(&worker) {
            s.stats.workers_lost += 1;
            s.wants.retain(|w| w.worker != worker);
            for l in s.leases.values_mut().filter(|l| l.worker == worker && l.delivered.is_none()) {
                l.delivered = Some(Delivered::Lost);
            }
        }
        self.changed.notify_all();
    }
}
