//! The supervisor's `--listen`: [`supervise`] with remote workers (and local slots) as its
//! executor, and the serving stopped once every trial has a result.

use super::{RemoteError, RemoteKeys, RemoteOptions, RemoteStats, RemoteWorkers};
use crate::experiment::{
    Experiment, ProgressObserver, ResultsError, ResultsStore, SessionTotals, TrialExecutor, supervise,
};
use crate::transport::{SessionOptions, TransportError};
use std::fmt;
use std::path::Path;
use std::time::Duration;

/// At most this many remote leases are under way at once. No thread waits for one: a lease's
/// outcome comes from the lease book when its report, its worker's loss or its time limit ends
/// it.
pub const MAX_REMOTE_LEASES: usize = 256;
/// How long the supervisor keeps answering "done" after the last result.
pub const DONE_LINGER: Duration = Duration::from_millis(2500);

/// The supervisor's Zenoh options: listening on `listen`, configured by `zenoh_config`, with the
/// link lease `link_lease`; checked (the endpoints parse, the file reads as a Zenoh
/// configuration) before anything is opened.
pub fn listen_options(
    listen: Option<&str>,
    zenoh_config: Option<&Path>,
    link_lease: Option<Duration>,
) -> Result<SessionOptions, TransportError> {
    let options = SessionOptions {
        listen: listen.iter().map(|s| s.to_string()).collect(),
        config_file: zenoh_config.map(Path::to_path_buf),
        link_lease,
        ..SessionOptions::default()
    };
    options.zenoh_config()?;
    Ok(options)
}

/// A supervisor serving an experiment to remote workers, not yet running its trials.
pub struct RemoteSupervisor<'a> {
    experiment: &'a Experiment,
    workers: RemoteWorkers,
    local_slots: usize,
    /// The session's options as [`SessionOptions::describe`] says them.
    described: String,
}

/// How a remote session ended: the supervisor's totals (or its results file's error) and the
/// remote workers' counts.
#[derive(Debug)]
pub struct RemoteSession {
    pub totals: Result<SessionTotals, ResultsError>,
    pub stats: RemoteStats,
}

impl<'a> RemoteSupervisor<'a> {
    /// Starts serving `experiment` (see [`RemoteWorkers::start`]); attempts also run on `local`,
    /// at most `local.1` at a time.
    pub fn start(
        experiment: &'a Experiment,
        options: RemoteOptions,
        local: Option<(Box<dyn TrialExecutor + Send>, usize)>,
    ) -> Result<Self, RemoteError> {
        let local_slots = local.as_ref().map_or(0, |l| l.1);
        let described = options.session.describe();
        let workers = RemoteWorkers::start(experiment, options, local)?;
        Ok(Self { experiment, workers, local_slots, described })
    }

    pub fn keys(&self) -> &RemoteKeys {
        self.workers.keys()
    }

    /// See [`RemoteWorkers::listening`].
    pub fn listening(&self) -> &[String] {
        self.workers.listening()
    }

    /// Where workers reach it: the endpoints bound (the ports the system chose for `:0`), else
    /// the session's options.
    pub fn serving_on(&self) -> String {
        match self.listening() {
            [] => self.described.clone(),
            bound => format!("listen {}", bound.join(",")),
        }
    }

    /// Runs every trial without a result in `store` (on the local slots and up to
    /// [`MAX_REMOTE_LEASES`] remote leases at once), then tells the workers for [`DONE_LINGER`] that the experiment is done.
    pub fn run(self, store: &mut ResultsStore, observer: &mut dyn ProgressObserver) -> RemoteSession {
        // The local slots run their attempts; one more places remote leases, which returns at once.
        let slots = self.local_slots + 1;
        let totals = supervise(self.experiment, store, &self.workers, slots, observer);
        RemoteSession { totals, stats: self.workers.shutdown(DONE_LINGER) }
    }
}

/// The counts as the supervisor logs them when it stops serving.
impl fmt::Display for RemoteStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} joined, {} left, {} lost (holding a lease); {} leases granted, {} given up; {} results rejected, {} late results taken",
            self.workers_seen,
            self.workers_left,
            self.workers_lost,
            self.leases_granted,
            self.leases_lost,
            self.results_rejected,
            self.late_results_accepted
        )
    }
}
