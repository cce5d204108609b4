//! Starting trials as the command line does, so that every front end (the `explore` binary, an
//! `examples/` program, a test) runs them one way: [`InProcessRun`], one trial in this thread with
//! its views; [`TrialsNetwork`], the Zenoh network an experiment's published trials go on.

mod in_process_run;
#[cfg(feature = "zenoh")]
mod trials_network;

pub use in_process_run::{InProcessOutcome, InProcessRun};
#[cfg(feature = "zenoh")]
pub use trials_network::{TrialsNetwork, TrialsNetworkError};
