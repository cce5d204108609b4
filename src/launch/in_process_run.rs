//! [`InProcessRun`]: one trial in this thread with the views a user asked for (an MCAP
//! recording, a live Foxglove view, a Zenoh publication), which `explore run` and `explore trial`
//! assemble the same way. A view never changes the trial: the same `trajectory_sha256` with or
//! without any of them.

use crate::config::TrialConfig;
use crate::message::TrialStatus;
use crate::recording::{McapRecorder, RecordingError, RecordingSummary};
use crate::runtime::{
    ObserverFanOut, TickMessages, TickObserver, TrialResult, TrialSetup, run_trial_observed,
};
use std::path::Path;

#[cfg(feature = "foxglove")]
use crate::recording::{FoxgloveLive, LiveSummary, LiveViewError};
#[cfg(feature = "zenoh")]
use crate::{
    codec::TrialKey,
    transport::{DeployError, PublishSummary, RouterEndpoint, TrialPublisher},
};

/// One in-process trial and its views, built before it runs: [`InProcessRun::record`],
/// [`InProcessRun::serve_foxglove`] and [`InProcessRun::publish`] each start one view (and fail
/// before a tick has run), [`InProcessRun::run`] runs the trial and stops them.
pub struct InProcessRun<'a> {
    config: &'a TrialConfig,
    setup: &'a TrialSetup,
    trial: String,
    robot: String,
    recorder: Option<McapRecorder>,
    #[cfg(feature = "foxglove")]
    live: Option<FoxgloveLive>,
    #[cfg(feature = "zenoh")]
    publisher: Option<TrialPublisher>,
}

/// What an [`InProcessRun`] gives back: the trial's result and what each view did.
pub struct InProcessOutcome {
    pub result: TrialResult,
    /// The recording, finished with the trial's summary as its last message; an error here
    /// leaves the trial's result intact.
    pub recording: Option<Result<RecordingSummary, RecordingError>>,
    #[cfg(feature = "foxglove")]
    pub served: Option<LiveSummary>,
    #[cfg(feature = "zenoh")]
    pub published: Option<PublishSummary>,
}

impl<'a> InProcessRun<'a> {
    /// The trial `setup` under `config`, named `trial` (robot `robot`) in the views' topics and
    /// keys; no view yet.
    pub fn new(config: &'a TrialConfig, setup: &'a TrialSetup, trial: &str, robot: &str) -> Self {
        Self {
            config,
            setup,
            trial: trial.to_owned(),
            robot: robot.to_owned(),
            recorder: None,
            #[cfg(feature = "foxglove")]
            live: None,
            #[cfg(feature = "zenoh")]
            publisher: None,
        }
    }

    /// Records the trial to the MCAP file `path` (written as a partial file and renamed when
    /// finished).
    pub fn record(&mut self, path: &Path) -> Result<(), RecordingError> {
        let recorder = McapRecorder::create(path, &self.trial, &self.robot, self.setup, self.config)?;
        self.recorder = Some(recorder);
        Ok(())
    }

    /// Serves a live view at `address` (HOST:PORT, port 0: a free one); returns its URL.
    #[cfg(feature = "foxglove")]
    pub fn serve_foxglove(&mut self, address: &str) -> Result<String, LiveViewError> {
        let live = FoxgloveLive::start(address, &self.trial, &self.robot, self.config.dt_s)?;
        let url = live.url();
        self.live = Some(live);
        Ok(url)
    }

    /// Publishes the trial on Zenoh as a deployed trial is published, on a session opened as a
    /// launcher's (`router`, `zenoh_config`), every payload sealed with `key`; returns the
    /// endpoint monitors connect to.
    #[cfg(feature = "zenoh")]
    pub fn publish(
        &mut self,
        router: &RouterEndpoint,
        zenoh_config: Option<&Path>,
        key: TrialKey,
    ) -> Result<String, DeployError> {
        use crate::codec::TrialSpec;
        use crate::transport::new_run_id;
        let spec = TrialSpec::new(new_run_id(), &self.trial, &self.robot, self.setup.start, self.config);
        let (publisher, endpoint) = TrialPublisher::serve(router, zenoh_config, &spec, key)?;
        self.publisher = Some(publisher);
        Ok(endpoint)
    }

    /// Holds the trial until something subscribes to its publication, at most `limit`; whether
    /// something did (true too when nothing is published).
    #[cfg(feature = "zenoh")]
    pub fn wait_for_watcher(&self, limit: std::time::Duration) -> bool {
        self.publisher.as_ref().is_none_or(|p| p.wait_for_watcher(limit))
    }

    /// Runs the trial to its end; `on_status` sees its status after every tick, before any view
    /// does (a pace it holds is the pace the views see).
    pub fn run(mut self, mut on_status: impl FnMut(&TrialStatus)) -> InProcessOutcome {
        let mut status = |t: &TickMessages<'_>| on_status(t.status);
        let mut observers = ObserverFanOut::new([&mut status as &mut dyn TickObserver]);
        if let Some(r) = self.recorder.as_mut() {
            observers.push(r);
        }
        #[cfg(feature = "foxglove")]
        if let Some(l) = self.live.as_mut() {
            observers.push(l);
        }
        #[cfg(feature = "zenoh")]
        if let Some(p) = self.publisher.as_mut() {
            observers.push(p);
        }
        let result = run_trial_observed(self.config, self.setup, &mut observers);
        drop(observers);
        InProcessOutcome {
            #[cfg(feature = "zenoh")]
            published: self.publisher.map(TrialPublisher::finish),
            #[cfg(feature = "foxglove")]
            served: self.live.map(FoxgloveLive::finish),
            recording: self.recorder.map(|mut r| {
                r.record_result(&result.summary);
                r.finish()
            }),
            result,
        }
    }
}
