//! Runtimes move messages between nodes. The in-process runtime runs a whole trial in one thread
//! as fast as the CPU allows.

mod in_process;
mod trial_result;

pub use in_process::{TrialError, TrialSetup, run_trial};
pub use trial_result::{NodeTiming, TrialResult, TrialSummary};
