//! Runtimes move messages between nodes. The in-process runtime runs a whole trial in one thread
//! as fast as the CPU allows; every runtime keeps its books with [`TrialRecord`].

mod heap_policy;
mod in_process;
mod process_memory;
mod progress_pace;
mod run_digest;
mod sim_pace;
mod trial_record;
mod trial_result;

pub use heap_policy::{MMAP_THRESHOLD_BYTES, return_large_blocks_to_os};
pub use in_process::{
    ObserverFanOut, TickMessages, TickObserver, TrialError, TrialSetup, run_trial, run_trial_observed,
    run_trial_with_strategy,
};
pub use process_memory::ProcessMemory;
pub use progress_pace::{LOG_PERIOD_SIM_S, ProgressPace, REDRAW_PERIOD, ShowProgress};
pub use run_digest::RunDigest;
pub use sim_pace::{InvalidPace, SimPace};
pub use trial_record::{COVERAGE_SAMPLE_PERIOD_S, NodeCounters, TrialRecord, cap_ticks, termination_at};
pub use trial_result::{CoverageSample, NodeTiming, TrajectoryError, TrialResult, TrialSummary};
