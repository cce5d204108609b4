//! [`supervise`]: runs an experiment's trials that have no result on parallel worker threads through a
//! [`TrialExecutor`], retries failed attempts up to `max_attempts`, appends each result once to the
//! [`ResultsStore`] and tells a [`ProgressObserver`] how it goes.

use super::attempt_done::AttemptDone;
use super::attempt_failure::AttemptFailure;
use super::plan::{Experiment, PlannedTrial};
use super::result_line::{ResultStatus, TrialResultLine};
use super::results_store::{ResultsError, ResultsStore};
use super::session_log::unix_now_s;
use super::work_queue::{Lease, WorkQueue};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How often the supervisor wakes to refresh its progress while waiting for results.
const PROGRESS_PERIOD: Duration = Duration::from_millis(250);

/// Where trial attempts run: one call runs one attempt to its end (or until `cancel` is set, when
/// it must stop what it started and return soon). Implementations: child processes of this
/// binary (`explore experiment`), and remote workers (`explore experiment --listen`).
pub trait TrialExecutor: Sync {
    fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool) -> AttemptOutcome;

    /// Starts an attempt whose outcome goes to `done`, and returns when the calling thread is
    /// free again. The default runs it here to its end ([`Self::run_attempt`]); remote workers
    /// return as soon as a worker has the lease and finish `done` when its report (or its loss,
    /// or its time limit) comes, so that no thread waits for a remote attempt.
    fn start_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool, done: AttemptDone) {
        done.finish(self.run_attempt(trial, attempt, cancel));
    }

    /// Waits until an attempt could start right away (for remote workers: one asked for a trial);
    /// `false` once `cancel` is set. The supervisor calls it before it takes a trial from the
    /// queue, so that trials wait in the queue rather than in a slot, and sets `cancel` when it is
    /// done so that no call waits forever. The default: always ready.
    fn wait_ready(&self, cancel: &AtomicBool) -> bool {
        !cancel.load(Ordering::SeqCst)
    }

    /// Called by the supervisor right after it sets `cancel`: an executor whose calls block on
    /// something other than `cancel` (a condition variable, a channel) wakes them here, so that
    /// they see it at once instead of polling for it. The default: nothing blocks.
    fn wake(&self) {}
}

/// How one attempt ended.
#[derive(Debug, Clone, PartialEq)]
pub enum AttemptOutcome {
    /// The trial's result (its `attempts` is set by the supervisor).
    Finished(Box<TrialResultLine>),
    /// The attempt crashed, exited non-zero, ran out of time or its worker was lost.
    Failed(AttemptFailure),
}

/// Counts the supervisor keeps while it runs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Progress {
    pub total: usize,
    /// Trials with an ok result (including those from earlier sessions).
    pub done: usize,
    /// Trials recorded as failed (including earlier sessions).
    pub failed: usize,
    pub running: usize,
    /// Attempts that failed and were handed out again, this session.
    pub retries: usize,
    /// Trials that got a result this session.
    pub finished_this_session: usize,
    pub elapsed_s: f64,
}

impl Progress {
    /// Estimated seconds until every trial has a result, from this session's rate.
    pub fn eta_s(&self) -> Option<f64> {
        let left = self.total.saturating_sub(self.done + self.failed);
        (self.finished_this_session > 0 && self.elapsed_s > 0.0)
            .then(|| left as f64 * self.elapsed_s / self.finished_this_session as f64)
    }
}

/// What the supervisor tells its observer.
#[derive(Debug)]
pub enum ProgressEvent<'a> {
    Started {
        trial: &'a PlannedTrial,
        attempt: u32,
    },
    /// A result was recorded (ok or failed).
    Recorded {
        line: &'a TrialResultLine,
    },
    /// An attempt failed and the trial was handed out again.
    Retrying {
        trial: &'a PlannedTrial,
        attempt: u32,
        reason: &'a str,
    },
    /// An outcome that did not belong to the trial it was handed back for.
    Rejected {
        index: usize,
        reason: String,
    },
    /// Nothing happened for a while.
    Tick,
}

pub trait ProgressObserver {
    fn on_event(&mut self, event: &ProgressEvent<'_>, progress: &Progress);
}

/// What a session achieved.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SessionTotals {
    pub completed: usize,
    pub failed: usize,
    pub retries: usize,
    pub wall_time_s: f64,
}

impl SessionTotals {
    /// The session's line, then the run's: of `trials` trials, how many have a result in
    /// `store` and how many of those failed.
    pub fn summary_line(&self, store: &ResultsStore, trials: usize) -> String {
        let with_result = store.results().len();
        let failed_in_run = store.results().values().filter(|l| l.status == ResultStatus::Failed).count();
        format!(
            "{} trials ok, {} failed, {} retries in {:.1} s this session; {with_result} of {trials} trials have a result ({failed_in_run} failed).",
            self.completed, self.failed, self.retries, self.wall_time_s,
        )
    }
}

enum Message {
    Started(Lease),
    Finished(Lease, AttemptOutcome),
}

/// Runs every trial of `experiment` that has no result in `store` on `slots` worker threads,
/// each of which hands attempts to `executor`. A failed attempt is retried up to the
/// experiment's `max_attempts`, then recorded as failed with its reason; each result is appended
/// to `store` (durably) as soon as it arrives. Returns when every trial has a result; on an error
/// of the results file it cancels the running attempts, waits for them and returns the error.
pub fn supervise(
    experiment: &Experiment,
    store: &mut ResultsStore,
    executor: &dyn TrialExecutor,
    slots: usize,
    observer: &mut dyn ProgressObserver,
) -> Result<SessionTotals, ResultsError> {
    let started = Instant::now();
    let pending: Vec<usize> =
        experiment.trials.iter().map(|t| t.index).filter(|i| !store.contains(*i)).collect();
    let mut progress = Progress { total: experiment.trials.len(), ..Progress::default() };
    for line in store.results().values() {
        match line.status {
            ResultStatus::Ok => progress.done += 1,
            ResultStatus::Failed => progress.failed += 1,
        }
    }
    let mut totals = SessionTotals::default();
    let mut left = pending.len();
    let queue = WorkQueue::new(pending);
    let cancel = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Message>();

    // Slot threads are started as attempts start, not up front: one is always waiting for the
    // executor to be ready (unless `slots` run), the others run an attempt each. So a remote
    // experiment keeps a thread per lease under way plus one, not one per possible lease.
    let idle = AtomicUsize::new(0);
    let live = AtomicUsize::new(0);
    let limit = slots.max(1).min(left.max(1));
    let outcome = std::thread::scope(|scope| {
        let spawn_slot = || {
            live.fetch_add(1, Ordering::SeqCst);
            let tx = tx.clone();
            let (queue, cancel, idle, live) = (&queue, &cancel, &idle, &live);
            scope.spawn(move || {
                run_slot(experiment, executor, queue, cancel, idle, &tx);
                live.fetch_sub(1, Ordering::SeqCst);
            });
        };
        spawn_slot();

        let result = (|| {
            while left > 0 {
                progress.elapsed_s = started.elapsed().as_secs_f64();
                let message = match rx.recv_timeout(PROGRESS_PERIOD) {
                    Ok(m) => m,
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        progress.running = queue.running();
                        observer.on_event(&ProgressEvent::Tick, &progress);
                        // A slot that panicked outside an attempt is gone: keep one waiting.
                        if live.load(Ordering::SeqCst) == 0 {
                            spawn_slot();
                        }
                        continue;
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                };
                match message {
                    Message::Started(lease) => {
                        // The waiting slot took this attempt: another waits for the next one.
                        if idle.load(Ordering::SeqCst) == 0 && live.load(Ordering::SeqCst) < limit {
                            spawn_slot();
                        }
                        progress.running = queue.running();
                        let trial = &experiment.trials[lease.index];
                        observer
                            .on_event(&ProgressEvent::Started { trial, attempt: lease.attempt }, &progress);
                    }
                    Message::Finished(lease, outcome) => {
                        if !queue.complete(&lease) {
                            let reason = "not an attempt under way".to_string();
                            observer
                                .on_event(&ProgressEvent::Rejected { index: lease.index, reason }, &progress);
                            continue;
                        }
                        let trial = &experiment.trials[lease.index];
                        let accepted = match outcome {
                            AttemptOutcome::Finished(line) => match check_line(experiment, trial, &line) {
                                Ok(()) => Ok(line),
                                Err(foreign) => {
                                    let reason = foreign.to_string();
                                    observer.on_event(
                                        &ProgressEvent::Rejected {
                                            index: lease.index,
                                            reason: reason.clone(),
                                        },
                                        &progress,
                                    );
                                    Err(reason)
                                }
                            },
                            AttemptOutcome::Failed(failure) => Err(failure.to_string()),
                        };
                        progress.running = queue.running();
                        let line = match accepted {
                            Ok(mut line) => {
                                line.attempts = lease.attempt;
                                line
                            }
                            Err(reason) if lease.attempt < experiment.max_attempts => {
                                queue.requeue(lease.index, lease.attempt + 1);
                                totals.retries += 1;
                                progress.retries += 1;
                                let ev = ProgressEvent::Retrying {
                                    trial,
                                    attempt: lease.attempt,
                                    reason: &reason,
                                };
                                observer.on_event(&ev, &progress);
                                continue;
                            }
                            Err(reason) => {
                                Box::new(TrialResultLine::failed(experiment, trial, lease.attempt, reason))
                            }
                        };
                        let mut line = *line;
                        line.recorded_unix_s = Some(unix_now_s());
                        let status = line.status;
                        if store.append(line)? {
                            left -= 1;
                            progress.finished_this_session += 1;
                            match status {
                                ResultStatus::Ok => {
                                    totals.completed += 1;
                                    progress.done += 1;
                                }
                                ResultStatus::Failed => {
                                    totals.failed += 1;
                                    progress.failed += 1;
                                }
                            }
                            progress.elapsed_s = started.elapsed().as_secs_f64();
                            if let Some(line) = store.results().get(&lease.index) {
                                observer.on_event(&ProgressEvent::Recorded { line }, &progress);
                            }
                        }
                    }
                }
            }
            Ok(())
        })();
        // On an error this cancels the running attempts; after the last result none runs, and it
        // releases the slots waiting in `wait_ready`.
        cancel.store(true, Ordering::SeqCst);
        executor.wake();
        queue.close();
        result
    });
    outcome?;
    totals.wall_time_s = started.elapsed().as_secs_f64();
    Ok(totals)
}

/// One slot thread: waits until `executor` is ready, takes the next attempt, runs it and sends
/// its outcome, again and again; leaves when another slot is already waiting (so that idle
/// slots do not pile up after a burst), when cancelled, or when the queue is closed.
fn run_slot(
    experiment: &Experiment,
    executor: &dyn TrialExecutor,
    queue: &WorkQueue,
    cancel: &AtomicBool,
    idle: &AtomicUsize,
    tx: &mpsc::Sender<Message>,
) {
    loop {
        if idle.fetch_add(1, Ordering::SeqCst) > 0 {
            idle.fetch_sub(1, Ordering::SeqCst);
            return;
        }
        let ready = executor.wait_ready(cancel);
        idle.fetch_sub(1, Ordering::SeqCst);
        if !ready {
            return;
        }
        let Some(lease) = queue.take() else { return };
        let trial = &experiment.trials[lease.index];
        let _ = tx.send(Message::Started(lease.clone()));
        let attempt = lease.attempt;
        let finished = tx.clone();
        let done = AttemptDone::new(move |outcome| {
            let _ = finished.send(Message::Finished(lease, outcome));
        });
        if cancel.load(Ordering::SeqCst) {
            done.finish(AttemptOutcome::Failed(AttemptFailure::Cancelled));
            continue;
        }
        // A panic drops `done` while unwinding, which reports the attempt as panicked.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            executor.start_attempt(trial, attempt, cancel, done)
        }));
    }
}

/// Why a result handed back for a trial is not one of it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum ForeignResult {
    #[error("result for trial {index} ({key}) handed back for trial {trial_index} ({trial_key})")]
    OtherTrial { index: usize, key: String, trial_index: usize, trial_key: String },
    #[error("result of another experiment (sha256 {0})")]
    OtherExperiment(String),
    #[error("ok result without a summary")]
    NoSummary,
}

/// Whether `line` is a result of `trial` of `experiment`.
fn check_line(
    experiment: &Experiment,
    trial: &PlannedTrial,
    line: &TrialResultLine,
) -> Result<(), ForeignResult> {
    if line.index != trial.index || line.key != trial.key {
        return Err(ForeignResult::OtherTrial {
            index: line.index,
            key: line.key.clone(),
            trial_index: trial.index,
            trial_key: trial.key.clone(),
        });
    }
    if line.experiment_sha256 != experiment.sha256 {
        return Err(ForeignResult::OtherExperiment(line.experiment_sha256.clone()));
    }
    if line.status == ResultStatus::Ok && line.summary.is_none() {
        return Err(ForeignResult::NoSummary);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::experiment_file::ExperimentFile;
    use crate::experiment::plan::sha256_hex;
    use std::sync::Mutex;

    const TEXT: &str = "name = \"s\"\nworlds = [\"cave\"]\nstrategies = [\"closest\", \"random\"]\nruns = 3\nmax_attempts = 2\n";

    fn experiment() -> Experiment {
        Experiment::resolve(
            &ExperimentFile::from_toml(TEXT).unwrap(),
            sha256_hex(TEXT.as_bytes()),
            ".".as_ref(),
        )
        .unwrap()
    }

    /// An ok result of `trial` whose sha is its index.
    fn ok_line(experiment: &Experiment, trial: &PlannedTrial) -> TrialResultLine {
        let mut line = TrialResultLine::failed(experiment, trial, 0, String::new());
        line.status = ResultStatus::Ok;
        line.reason = None;
        line.summary = Some(crate::experiment::result_line::TrialMetrics {
            path_length_m: trial.index as f64,
            coverage: 1.0,
            coverage_aligned: None,
            sim_time_s: 1.0,
            wall_time_s: 0.0,
            ticks: 1,
            goals: 0,
            plans: 0,
            termination: crate::message::Termination::NoFrontier,
            trajectory_sha256: format!("{}", trial.index),
            run_digest: None,
            blocked_moves: 0,
            ate_rmse_m: None,
            ate_max_m: None,
            ate_aligned_rmse_m: None,
            rpe_1m_translation_rmse_m: None,
            rpe_1m_rotation_rmse_deg: None,
            map_inconsistent_fraction: None,
            anchor_heading_sigma_deg: None,
            registration_failures: 0,
            coverage_curve: vec![],
        });
        line
    }

    /// Fails trial 1 once and trial 4 always; answers trial 2 with trial 3's result once.
    struct Flaky {
        experiment: Experiment,
        calls: AtomicUsize,
        seen: Mutex<Vec<(usize, u32)>>,
    }

    impl TrialExecutor for Flaky {
        fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, _cancel: &AtomicBool) -> AttemptOutcome {
            self.calls.fetch_add(1, Ordering::SeqCst);
            self.seen.lock().unwrap().push((trial.index, attempt));
            let line = ok_line(&self.experiment, trial);
            match (trial.index, attempt) {
                (1, 1) => AttemptOutcome::Failed(AttemptFailure::Exited {
                    how: "exited with status 134".into(),
                    last_line: None,
                }),
                (4, _) => AttemptOutcome::Failed(AttemptFailure::TimeLimit { limit_s: 5.0 }),
                (2, 1) => {
                    let mut wrong = line.clone();
                    wrong.index = 3;
                    wrong.key = self.experiment.trials[3].key.clone();
                    AttemptOutcome::Finished(Box::new(wrong))
                }
                _ => AttemptOutcome::Finished(Box::new(line)),
            }
        }
    }

    struct Count(usize, usize);
    impl ProgressObserver for Count {
        fn on_event(&mut self, e: &ProgressEvent<'_>, _p: &Progress) {
            match e {
                ProgressEvent::Rejected { .. } => self.0 += 1,
                ProgressEvent::Retrying { .. } => self.1 += 1,
                _ => {}
            }
        }
    }

    /// Ready for at most two attempts at once (as two remote workers asking one lease each);
    /// counts the slot threads waiting or running at once.
    struct TwoAtATime {
        experiment: Experiment,
        state: Mutex<Gate>,
        changed: std::sync::Condvar,
    }

    #[derive(Default)]
    struct Gate {
        /// Attempts under way or reserved by a ready slot.
        taken: usize,
        /// Slot threads in `wait_ready` or `run_attempt`, now and at most.
        inside: usize,
        max_inside: usize,
    }

    impl TrialExecutor for TwoAtATime {
        fn wait_ready(&self, cancel: &AtomicBool) -> bool {
            let mut g = self.state.lock().unwrap();
            g.inside += 1;
            g.max_inside = g.max_inside.max(g.inside);
            while g.taken >= 2 && !cancel.load(Ordering::SeqCst) {
                g = self.changed.wait(g).unwrap();
            }
            if cancel.load(Ordering::SeqCst) {
                g.inside -= 1;
                return false;
            }
            g.taken += 1;
            true
        }

        fn wake(&self) {
            let _g = self.state.lock().unwrap();
            self.changed.notify_all();
        }

        fn run_attempt(&self, trial: &PlannedTrial, _attempt: u32, _cancel: &AtomicBool) -> AttemptOutcome {
            std::thread::sleep(Duration::from_millis(5));
            let mut g = self.state.lock().unwrap();
            g.taken -= 1;
            g.inside -= 1;
            self.changed.notify_all();
            AttemptOutcome::Finished(Box::new(ok_line(&self.experiment, trial)))
        }
    }

    /// The experiment and a new results store for it in a fresh directory `explore-NAME-PID`.
    fn fresh(name: &str) -> (Experiment, std::path::PathBuf, ResultsStore) {
        let e = experiment();
        let dir = std::env::temp_dir().join(format!("explore-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (store, _) = ResultsStore::open(&dir, Some(&e.sha256), false).unwrap();
        (e, dir, store)
    }

    #[test]
    fn slot_threads_follow_the_attempts_under_way_not_the_slot_count() {
        let (e, dir, mut store) = fresh("supervise-slots");
        let exec = TwoAtATime { experiment: e.clone(), state: Mutex::default(), changed: Default::default() };
        // 256 slots, as for remote workers, and 6 trials: two run at a time, one slot waits.
        let totals = supervise(&e, &mut store, &exec, 256, &mut Count(0, 0)).unwrap();
        assert_eq!(totals.completed, 6);
        let max_inside = exec.state.lock().unwrap().max_inside;
        assert!((2..=3).contains(&max_inside), "{max_inside} slot threads at once");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn retries_then_records_failures_and_rejects_foreign_results() {
        let (e, dir, mut store) = fresh("supervise");
        let exec = Flaky { experiment: e.clone(), calls: AtomicUsize::new(0), seen: Mutex::new(vec![]) };
        let mut obs = Count(0, 0);
        let totals = supervise(&e, &mut store, &exec, 2, &mut obs).unwrap();
        assert_eq!(totals.completed, 5);
        assert_eq!(totals.failed, 1);
        assert_eq!(totals.retries, 3, "trial 1 once, trial 2 once, trial 4 once");
        assert_eq!(obs.0, 1, "trial 3's result handed back for trial 2 is rejected");
        let r = store.results();
        assert_eq!(r.len(), 6);
        assert_eq!(r[&1].attempts, 2);
        assert_eq!(r[&4].status, ResultStatus::Failed);
        assert_eq!(r[&4].attempts, 2);
        assert!(r[&4].reason.as_deref().unwrap().contains("time limit"));
        assert_eq!(r[&3].summary.as_ref().unwrap().trajectory_sha256, "3");
        assert_eq!(r[&2].summary.as_ref().unwrap().trajectory_sha256, "2");
        // Resuming with everything done runs nothing.
        drop(store);
        let (mut store, _) = ResultsStore::open(&dir, Some(&e.sha256), true).unwrap();
        let before = exec.calls.load(Ordering::SeqCst);
        let totals = supervise(&e, &mut store, &exec, 2, &mut obs).unwrap();
        assert_eq!((totals.completed, exec.calls.load(Ordering::SeqCst)), (0, before));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
