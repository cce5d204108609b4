//! What a remote worker tells its observer, and why it stops.

use super::RemoteError;
use super::wire::{LeaseGrant, ReportedOutcome, ResultReply};
use crate::experiment::{Experiment, ExperimentError};
use crate::output::OutputError;
use crate::transport::TransportError;
use std::fmt;
use std::path::{Path, PathBuf};

/// A step of a worker's work; its `Display` is the worker's log line.
#[derive(Debug)]
pub enum WorkerEvent<'a> {
    /// The worker found the supervisor's experiment and joined it; its files go to `dir`.
    Joined { worker: &'a str, experiment: &'a Experiment, slots: usize, dir: &'a Path },
    /// A slot was leased an attempt.
    Leased { worker: &'a str, slot: usize, grant: &'a LeaseGrant },
    /// The supervisor answered an attempt's report.
    Reported {
        worker: &'a str,
        slot: usize,
        index: usize,
        outcome: &'a ReportedOutcome,
        reply: &'a ResultReply,
    },
    /// No supervisor acknowledged an attempt's report; it is kept in `kept` (if it could be
    /// written), for a restart of the worker to offer again.
    NotTaken { worker: &'a str, slot: usize, index: usize, kept: Option<&'a Path> },
    /// A report an earlier run of the worker kept was offered and answered.
    Offered { worker: &'a str, index: usize, path: &'a Path, reply: &'a ResultReply },
    /// The supervisor said the experiment is done.
    Done { worker: &'a str, attempts: usize },
}

impl fmt::Display for WorkerEvent<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Joined { worker, experiment, slots, dir } => write!(
                f,
                "worker {worker}: experiment {} ({} trials, sha256 {}), {slots} slots, files in {}",
                experiment.name,
                experiment.trials.len(),
                &experiment.sha256[..16],
                dir.display()
            ),
            Self::Leased { worker, slot, grant } => write!(
                f,
                "worker {worker}: slot {slot}: lease {} trial {} ({}) attempt {}",
                grant.lease_id, grant.index, grant.key, grant.attempt
            ),
            Self::Reported { worker, slot, index, outcome, reply } => {
                write!(f, "worker {worker}: slot {slot}: trial {index} ")?;
                match outcome {
                    ReportedOutcome::Finished { .. } => write!(f, "ok")?,
                    ReportedOutcome::Failed { reason } => write!(f, "failed: {reason}")?,
                }
                match reply {
                    ResultReply::Accepted => write!(f, "; result accepted"),
                    ResultReply::Rejected { reason } => write!(f, "; result rejected: {reason}"),
                }
            }
            Self::NotTaken { worker, slot, index, kept } => {
                write!(
                    f,
                    "worker {worker}: slot {slot}: trial {index}: the supervisor did not take the result"
                )?;
                match kept {
                    Some(p) => write!(
                        f,
                        "; kept in {} (a worker restarted with this --out offers it again)",
                        p.display()
                    ),
                    None => Ok(()),
                }
            }
            Self::Offered { worker, index, path, reply } => {
                write!(f, "worker {worker}: trial {index}: the result kept in {} ", path.display())?;
                match reply {
                    ResultReply::Accepted => write!(f, "was accepted"),
                    ResultReply::Rejected { reason } => write!(f, "was rejected: {reason}"),
                }
            }
            Self::Done { worker, attempts } => {
                write!(f, "worker {worker}: the experiment is done; ran {attempts} attempts")
            }
        }
    }
}

/// Why a worker stopped before the experiment was done.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(transparent)]
    Remote(#[from] RemoteError),
    #[error("no supervisor within {waited_s:.0} s")]
    Unreachable {
        waited_s: f64,
        #[source]
        source: TransportError,
    },
    #[error("{}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("the supervisor's experiment {name} does not resolve on this worker")]
    Unresolved {
        name: String,
        #[source]
        source: Box<ExperimentError>,
    },
    #[error(
        "the supervisor's experiment {name} (sha256 {sha256}, {trials} trials) resolves here as sha256 {local_sha256} with {local_trials} trials"
    )]
    Mismatch { name: String, sha256: String, trials: u64, local_sha256: String, local_trials: usize },
    #[error("declaring the liveliness token {key}: {message}")]
    Token { key: String, message: String },
    #[error("the supervisor refused this worker: {reason}")]
    Refused { reason: String },
    #[error(
        "the supervisor has not answered for {waited_s:.0} s though its liveliness token is there (the network between us is down, or it is overloaded)"
    )]
    Silent { waited_s: f64 },
    #[error(
        "the supervisor is gone (its liveliness token {key} went away) and has not answered for {waited_s:.0} s: it finished the experiment, or it was stopped or cut off; this worker never heard which"
    )]
    SupervisorGone { key: String, waited_s: f64 },
    #[error("a slot task failed: {0}")]
    SlotTask(String),
    #[error("interrupted after {attempts} attempts")]
    Interrupted { attempts: usize },
}
