//! Remote workers of an experiment over Zenoh: `explore worker --connect tcp/HOST:PORT` pulls
//! trials from the supervisor (`explore experiment FILE --listen tcp/HOST:PORT`), runs them and
//! sends back their results. The supervisor's side ([`RemoteWorkers`]) is a
//! [`crate::experiment::TrialExecutor`], so the supervisor's queue, retries and results store
//! (exactly once, fsync) are the same as for local workers.
//!
//! Key space, under `explore/experiment/<id>` with `<id>` the first 16 hex digits of the
//! experiment file's SHA-256 ([`RemoteKeys`]):
//! - `…/info` (queryable, supervisor): the experiment's name, hash and file bytes
//!   ([`ExperimentOffer`]); a worker discovers a supervisor with a `get` on
//!   `explore/experiment/*/info`, writes the file locally and checks its hash;
//! - `…/lease` (queryable, supervisor): a worker's [`LeaseRequest`] (one per free slot) is held
//!   up to [`LEASE_HOLD`] and answered with a [`LeaseReply`]: a trial to run, wait, or done;
//! - `…/result` (queryable, supervisor): a worker's [`ResultReport`] for a lease, answered with
//!   a [`ResultReply`]; a report for a lease that is not under way on that worker is rejected,
//!   logged and counted;
//! - `…/worker/<worker-id>` (liveliness token, worker): when it goes away, the worker's leases
//!   are failed attempts and their trials are handed out again (up to the experiment's
//!   `max_attempts`); `…/supervisor` (liveliness token, supervisor).
//!
//! Payloads ([`wire`]): the project's one framing, [`crate::codec`]'s (its 32-byte header with
//! kinds 15 to 19, the bincode body, an all-zero tag: not sealed). A trial's result travels as the
//! JSON of its [`crate::experiment::TrialResultLine`], with the trial's output files.

mod error;
mod keys;
mod lease_book;
mod serve;
mod serving_tasks;
mod trial_files;
pub mod wire;
mod worker;
mod worker_client;
mod worker_events;
mod worker_pool;

pub use error::RemoteError;
pub use keys::{RemoteKeys, experiment_id, validate_worker_id};
pub use serve::{DONE_LINGER, MAX_REMOTE_LEASES, RemoteSession, RemoteSupervisor, listen_options};
pub use wire::{
    ExperimentOffer, LeaseGrant, LeaseReply, LeaseRequest, ReportedOutcome, ResultReply, ResultReport,
    TrialFile,
};
pub use worker::{WorkerOptions, WorkerSummary, run_worker};
pub use worker_client::{
    DISCOVERY_KEY, LEASE_QUERY_TIMEOUT, discover, request_lease, send_result, supervisor_alive,
};
pub use worker_events::{WorkerError, WorkerEvent};
pub use worker_pool::{RemoteOptions, RemoteStats, RemoteWorkers};

use std::time::Duration;

/// How long the supervisor holds a worker's lease request when no trial is ready, before it
/// answers "wait" (the worker asks again at once): long polling without a lost lease when a
/// worker's query times out (its timeout is [`LEASE_QUERY_TIMEOUT`], much longer).
pub const LEASE_HOLD: Duration = Duration::from_millis(1000);
/// Time a remote attempt may take beyond the experiment's `time_limit_s` (the worker kills its
/// trial at the limit and reports; this covers starting it and sending the result) before the
/// supervisor gives the lease up and hands the trial out again.
pub const LEASE_GRACE: Duration = Duration::from_secs(30);
/// Upper bound on the output files of one trial sent back with its result.
pub const TRIAL_FILES_LIMIT_BYTES: usize = 64 << 20;
