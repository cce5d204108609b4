//! The lease book: the supervisor's record of held lease requests, leases under way (each with
//! the [`AttemptDone`] its outcome goes to), workers alive and slots free, shared between the
//! serving tasks, the leases' deadline tasks and the supervisor's slots. A lease ends here: its
//! worker's report, its worker's loss, its time limit or the supervisor's cancel finishes it.

use super::wire::{LeaseGrant, LeaseReply, ResultReply, ResultReport};
use super::{LEASE_GRACE, LEASE_HOLD, RemoteStats};
use crate::experiment::{AttemptDone, AttemptFailure, AttemptOutcome, PlannedTrial};
use std::collections::{HashMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::oneshot;

pub(super) struct Want {
    id: u64,
    pub(super) worker: String,
    pub(super) tx: oneshot::Sender<LeaseGrant>,
}

/// What a lease under way owes the supervisor: its attempt's outcome, for its trial.
pub(super) struct Pending {
    pub(super) done: AttemptDone,
    pub(super) trial: PlannedTrial,
}

pub(super) struct ActiveLease {
    pub(super) worker: String,
    pub(super) index: usize,
    pub(super) attempt: u32,
    /// `None` for an orphan (its worker was lost, its attempt already failed).
    pub(super) pending: Option<Pending>,
}

/// A lease its worker's report ended: the report, to be recorded (files stored under `out`)
/// off the lock, and where its outcome goes.
pub(super) struct ReportedLease {
    pub(super) pending: Pending,
    pub(super) report: ResultReport,
    pub(super) out: PathBuf,
}

impl ReportedLease {
    /// Stores the report's files and finishes the attempt with its result.
    pub(super) fn record(self) {
        let outcome = super::trial_files::record_report(&self.out, &self.pending.trial, self.report);
        self.pending.done.finish(outcome);
    }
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
    /// The run's output directory, where reported trials' files go.
    pub(super) out: PathBuf,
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

    /// A worker's report: accepted for a lease under way on that worker (which it ends: the
    /// caller records it), and for a lease of a worker since lost whose trial nobody else has
    /// been given yet (taken by the trial's next attempt, [`State::late`]).
    pub(super) fn deliver(&self, report: ResultReport) -> (ResultReply, Option<ReportedLease>) {
        let mut s = self.lock();
        if !s.leases.contains_key(&report.lease_id) && s.orphans.contains_key(&report.lease_id) {
            return (self.deliver_late(s, report), None);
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
            Some(_) => None,
        };
        if let Some(reason) = reason {
            return (reject(&mut s, &report, reason), None);
        }
        let lease = s.leases.remove(&report.lease_id);
        // A lease fewer under way can let a waiting slot go on.
        self.changed.notify_all();
        let out = s.out.clone();
        let reported = lease.and_then(|l| l.pending).map(|pending| ReportedLease { pending, report, out });
        (ResultReply::Accepted, reported)
    }

    /// Lease `lease_id` ran past `limit` without a report: its attempt fails and its trial is
    /// free to be handed out again. Nothing if it has ended already.
    pub(super) fn expire(&self, lease_id: u64, limit: Duration) {
        let mut s = self.lock();
        let Some(lease) = s.leases.remove(&lease_id) else { return };
        s.stats.leases_lost += 1;
        self.changed.notify_all();
        let failure = AttemptFailure::NoReport {
            worker: lease.worker,
            limit_s: limit.as_secs_f64(),
            grace_s: LEASE_GRACE.as_secs(),
        };
        if let Some(p) = lease.pending {
            p.done.finish(AttemptOutcome::Failed(failure));
        }
    }

    /// The supervisor is cancelling: every lease under way ends as a cancelled attempt.
    pub(super) fn cancel_all(&self) {
        let mut s = self.lock();
        let ended: Vec<ActiveLease> = s.leases.drain().map(|(_, l)| l).collect();
        s.stats.leases_lost += ended.len() as u64;
        self.changed.notify_all();
        for p in ended.into_iter().filter_map(|l| l.pending) {
            p.done.finish(AttemptOutcome::Failed(AttemptFailure::Cancelled));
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
            let held: Vec<u64> =
                s.leases.iter().filter(|(_, l)| l.worker == worker).map(|(id, _)| *id).collect();
            if held.is_empty() {
                s.stats.workers_left += 1;
            } else {
                s.stats.workers_lost += 1;
            }
            s.wants.retain(|w| w.worker != worker);
            // Its leases' attempts fail; a report that still comes is taken while nobody else
            // has the trial ([`Self::deliver`]).
            for id in held {
                let Some(mut lease) = s.leases.remove(&id) else { continue };
                s.stats.leases_lost += 1;
                let pending = lease.pending.take();
                s.orphans.insert(id, lease);
                if let Some(p) = pending {
                    p.done.finish(AttemptOutcome::Failed(AttemptFailure::WorkerLost {
                        worker: worker.clone(),
                    }));
                }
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
        ActiveLease { worker: worker.into(), index, attempt: 1, pending: None }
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
        assert!(s.leases.is_empty() && s.orphans.contains_key(&0), "the lost worker's lease is an orphan");
    }

    /// A lease whose attempt's outcome goes to `tx`, for trial 0 of a one-trial experiment.
    fn pending_lease(worker: &str, tx: &std::sync::mpsc::Sender<AttemptOutcome>) -> ActiveLease {
        let text = "name = \"t\"\nworlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 1\n";
        let file = crate::experiment::ExperimentFile::from_toml(text).unwrap();
        let experiment =
            crate::experiment::Experiment::resolve(&file, "0".repeat(64), std::path::Path::new(".")).unwrap();
        let tx = tx.clone();
        let done = AttemptDone::new(move |o| tx.send(o).unwrap());
        ActiveLease {
            pending: Some(Pending { done, trial: experiment.trials[0].clone() }),
            ..lease(worker, 0)
        }
    }

    #[test]
    fn a_lease_ends_once_by_its_time_limit_its_worker_s_loss_or_the_cancel() {
        let (tx, rx) = std::sync::mpsc::channel();
        let shared = Shared::default();
        shared.token("w1".into(), true);
        shared.lock().leases.insert(1, pending_lease("w1", &tx));
        shared.lock().leases.insert(2, pending_lease("w1", &tx));
        shared.lock().leases.insert(3, pending_lease("w2", &tx));
        shared.expire(1, Duration::from_secs(150));
        match rx.try_recv() {
            Ok(AttemptOutcome::Failed(AttemptFailure::NoReport { worker, limit_s, .. })) => {
                assert_eq!((worker.as_str(), limit_s), ("w1", 150.0))
            }
            other => panic!("expected no report, got {other:?}"),
        }
        shared.expire(1, Duration::from_secs(150));
        assert!(rx.try_recv().is_err(), "an ended lease ends once");
        shared.token("w1".into(), false);
        assert!(matches!(rx.try_recv(), Ok(AttemptOutcome::Failed(AttemptFailure::WorkerLost { .. }))));
        shared.cancel_all();
        assert_eq!(rx.try_recv(), Ok(AttemptOutcome::Failed(AttemptFailure::Cancelled)));
        assert!(rx.try_recv().is_err());
        let s = shared.lock();
        assert!(s.leases.is_empty() && s.orphans.contains_key(&2));
        assert_eq!(s.stats.leases_lost, 3);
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
        assert_eq!(shared.deliver(report(7, "w1", 3)).0, ResultReply::Accepted);
        assert!(shared.lock().late.contains_key(&3), "the trial's next attempt takes it");
        let rejected = |r: ResultReply| match r {
            ResultReply::Rejected { reason } => reason,
            ResultReply::Accepted => panic!("accepted"),
        };
        let again = rejected(shared.deliver(report(7, "w1", 3)).0);
        assert!(again.contains("not under way"), "{again}");
        let released = rejected(shared.deliver(report(8, "w1", 4)).0);
        assert!(released.contains("given to worker w2"), "{released}");
        let local = rejected(shared.deliver(report(10, "w1", 5)).0);
        assert!(local.contains("local slot"), "{local}");
        let other = rejected(shared.deliver(report(10, "w9", 5)).0);
        assert!(other.contains("on worker w1, not trial 5 on w9"), "{other}");
        let s = shared.lock();
        assert_eq!((s.stats.late_results_accepted, s.stats.results_rejected), (1, 4));
    }
}
