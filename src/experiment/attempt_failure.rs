//! [`AttemptFailure`]: why one attempt of a trial failed, from whichever executor ran it (a child
//! process, a remote worker, the supervisor itself). A result line records its text as `reason`.

use std::path::PathBuf;

/// Why an attempt failed. Its text is the `reason` of the trial's result line when the trial
/// runs out of attempts, and of the retry line in the supervisor's log.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AttemptFailure {
    /// The supervisor stopped the attempt (the experiment ended or its results file failed).
    #[error("cancelled")]
    Cancelled,
    /// The thread that ran the attempt panicked.
    #[error("the worker thread panicked")]
    Panicked,
    /// A file the attempt needs could not be made or opened.
    #[error("cannot {action} {}: {message}", path.display())]
    File { action: &'static str, path: PathBuf, message: String },
    #[error("cannot share the trial log with the child")]
    LogNotShared,
    #[error("cannot start {}: {message}", exe.display())]
    Start { exe: PathBuf, message: String },
    #[error("cannot wait for the trial process: {message}")]
    Wait { message: String },
    #[error("exceeded the time limit of {limit_s} s and was killed")]
    TimeLimit { limit_s: f64 },
    /// The trial process exited unsuccessfully: `how` (its status or signal) and the last line
    /// it logged, if any.
    #[error("the trial process {how}{}", last_line.as_ref().map_or(String::new(), |l| format!(": {l}")))]
    Exited { how: String, last_line: Option<String> },
    #[error("the trial process wrote no {}: {message}", path.display())]
    NoResult { path: PathBuf, message: String },
    #[error("{} is not a trial result: {message}", path.display())]
    NotAResult { path: PathBuf, message: String },
    /// A remote worker ran the attempt and it failed there, for this reason.
    #[error("on worker {worker}: {reason}")]
    OnWorker { worker: String, reason: String },
    #[error("worker {worker} sent a result that is not a trial result: {message}")]
    BadReport { worker: String, message: String },
    #[error("worker {worker} was lost (its liveliness token went away)")]
    WorkerLost { worker: String },
    #[error("worker {worker} did not report within {limit_s:.0} s (the time limit and {grace_s} s grace)")]
    NoReport { worker: String, limit_s: f64, grace_s: u64 },
    /// The worker was leased a trial its own copy of the experiment does not have.
    #[error("trial {index} ({key}) is not trial {index} of the worker's copy")]
    UnknownTrial { index: usize, key: String },
    /// The worker's task running the attempt failed (panicked or was aborted).
    #[error("the trial task failed: {message}")]
    Task { message: String },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texts are the result lines' `reason`s as before the enum (tests and users grep them).
    #[test]
    fn texts_are_the_recorded_reasons() {
        let exited =
            AttemptFailure::Exited { how: "exited with status 2".into(), last_line: Some("error: x".into()) };
        assert_eq!(exited.to_string(), "the trial process exited with status 2: error: x");
        let quiet = AttemptFailure::Exited { how: "was killed by signal 9".into(), last_line: None };
        assert_eq!(quiet.to_string(), "the trial process was killed by signal 9");
        assert_eq!(
            AttemptFailure::TimeLimit { limit_s: 5.0 }.to_string(),
            "exceeded the time limit of 5 s and was killed"
        );
        assert_eq!(
            AttemptFailure::NoReport { worker: "w1".into(), limit_s: 65.4, grace_s: 60 }.to_string(),
            "worker w1 did not report within 65 s (the time limit and 60 s grace)"
        );
        let file = AttemptFailure::File { action: "create", path: "/x/y".into(), message: "denied".into() };
        assert_eq!(file.to_string(), "cannot create /x/y: denied");
    }
}
