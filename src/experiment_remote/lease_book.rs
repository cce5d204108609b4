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
    /// Leases whose worker was lost: a report that still comes for one is taken as long as its
    /// trial has not been handed to anyone else ([`Shared::deliver`]).
    pub(super) orphans: HashMap<u64, ActiveLease>,
    /// Such late reports, by trial index, for the trial's next attempt to take instead of running.
    pub(super) late: HashMap<usize, ResultReport>,
    /// Trials whose attempt runs on a local slot now.
    pub(super) running_locally: HashSet<usize>,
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

    /// A worker's report: accepted for a lease under way on that worker, and for a lease of a
    /// worker since lost whose trial nobody else has been given yet (taken by the trial's next
    /// attempt, [`State::late`]).
    pub(super) fn deliver(&self, report: ResultReport) -> ResultReply {
        let mut s = self.lock();
        if !s.leases.contains_key(&report.lease_id) && s.orphans.contains_key(&report.lease_id) {
            return self.deliver_late(s, report);
        }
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
            Some(reason) => reject(&mut s, &report, reason),
        }
    }

    /// A report for the lease of a lost worker (`report.lease_id` is in `orphans`).
    fn deliver_late(&self, mut s: MutexGuard<'_, State>, report: ResultReport) -> ResultReply {
        let orphan = &s.orphans[&report.lease_id];
        let index = orphan.index;
        let reason = if orphan.worker != report.worker || index as u64 != report.index {
            Some(format!(
                "lease {} was trial {index} on worker {}, not trial {} on {}",
                report.lease_id, orphan.worker, report.index, report.worker
            ))
        } else if let Some(l) = s.leases.values().find(|l| l.index == index) {
            Some(format!("trial {index} was lost with its worker and given to worker {} since", l.worker))
        } else if s.running_locally.contains(&index) {
            Some(format!("trial {index} was lost with its worker and runs on a local slot since"))
        } else {
            None
        };
        match reason {
            Some(reason) => reject(&mut s, &report, reason),
            None => {
                s.orphans.remove(&report.lease_id);
                s.stats.late_results_accepted += 1;
                tracing::info!(worker = %report.worker, trial = index, "took a late result of a lost worker");
                s.late.insert(index, report);
                self.changed.notify_all();
                ResultReply::Accepted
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
            // Lost while it held work; otherwise it left (after the end, or between trials).
            let held = s.leases.values().any(|l| l.worker == worker && l.delivered.is_none());
            if held {
                s.stats.workers_lost += 1;
            } else {
                s.stats.workers_left += 1;
            }
            s.wants.retain(|w| w.worker != worker);
            for l in s.leases.values_mut().filter(|l| l.worker == worker && l.delivered.is_none()) {
                l.delivered = Some(Delivered::Lost);
            }
        }
        self.changed.notify_all();
    }
}

fn reject(s: &mut State, report: &ResultReport, reason: String) -> ResultReply {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment_remote::wire::ReportedOutcome;

    fn lease(worker: &str, index: usize) -> ActiveLease {
        ActiveLease { worker: worker.into(), index, attempt: 1, delivered: None }
    }

    fn report(lease_id: u64, worker: &str, index: u64) -> ResultReport {
        ResultReport {
            lease_id,
            worker: worker.into(),
            index,
            attempt: 1,
            outcome: ReportedOutcome::Failed { reason: "test".into() },
            files: vec![],
        }
    }

    #[test]
    fn a_worker_that_goes_while_holding_a_lease_is_lost_and_one_holding_none_left() {
        let shared = Shared::default();
        for w in ["w1", "w2"] {
            shared.token(w.into(), true);
        }
        shared.lock().leases.insert(0, lease("w1", 0));
        shared.token("w1".into(), false);
        shared.token("w2".into(), false);
        let s = shared.lock();
        assert_eq!((s.stats.workers_seen, s.stats.workers_lost, s.stats.workers_left), (2, 1, 1));
        assert!(matches!(s.leases[&0].delivered, Some(Delivered::Lost)));
    }

    #[test]
    fn a_lost_worker_s_late_result_is_taken_until_its_trial_is_given_to_anyone_else() {
        let shared = Shared::default();
        {
            let mut s = shared.lock();
            s.orphans.insert(7, lease("w1", 3));
            s.orphans.insert(8, lease("w1", 4));
            s.leases.insert(9, lease("w2", 4));
            s.orphans.insert(10, lease("w1", 5));
            s.running_locally.insert(5);
        }
        assert_eq!(shared.deliver(report(7, "w1", 3)), ResultReply::Accepted);
        assert!(shared.lock().late.contains_key(&3), "the trial's next attempt takes it");
        let rejected = |r: ResultReply| match r {
            ResultReply::Rejected { reason } => reason,
            ResultReply::Accepted => panic!("accepted"),
        };
        let again = rejected(shared.deliver(report(7, "w1", 3)));
        assert!(again.contains("not under way"), "{again}");
        let released = rejected(shared.deliver(report(8, "w1", 4)));
        assert!(released.contains("given to worker w2"), "{released}");
        let local = rejected(shared.deliver(report(10, "w1", 5)));
        assert!(local.contains("local slot"), "{local}");
        let other = rejected(shared.deliver(report(10, "w9", 5)));
        assert!(other.contains("on worker w1, not trial 5 on w9"), "{other}");
        let s = shared.lock();
        assert_eq!((s.stats.late_results_accepted, s.stats.results_rejected), (1, 4));
    }
}
