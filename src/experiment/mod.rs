//! Experiments: many trials — worlds × strategies × parameter sweeps × seeds — described by one
//! TOML file, run by a supervisor on parallel workers, recorded one JSON line per trial in
//! `results.jsonl`, and summarised in a report with the paper's Tables 1–3 and Fig. 8 beside ours.
//!
//! File → raw ([`ExperimentFile`]) → resolved ([`Experiment`], its trials [`PlannedTrial`] in a
//! stable order). The supervisor ([`supervise`]) hands trials from a [`WorkQueue`] to a
//! [`TrialExecutor`] (where trials run: child processes, remote workers), retries
//! failed attempts, and appends each result once to the [`ResultsStore`]. No zenoh, no tokio.

mod attempt_done;
mod attempt_failure;
mod chart;
mod child_trials;
mod experiment_file;
mod missing;
mod paper;
mod plan;
mod raster;
mod report;
mod report_figures;
mod report_slam;
mod result_line;
mod results_store;
mod run_dir;
mod run_setup;
mod session_log;
pub mod stats;
mod supervisor;
mod trial_attempt;
mod work_queue;

pub use attempt_done::AttemptDone;
pub use attempt_failure::AttemptFailure;
pub use chart::{Anchor, Raster, Rgb, Scene, Shape};
pub use child_trials::{ChildTrials, TRIAL_LOG_FILE, TrialDeploy};
pub use experiment_file::{ExperimentFile, StrategyEntry, SweepEntry};
pub use missing::{MissingError, MissingReason, MissingTrial, missing_trials};
pub use paper::{PAPER_RESULTS, PAPER_RUNS, PaperResult, paper_result};
pub use plan::{
    Experiment, ExperimentError, FIRST_SEED_DEFAULT, MAX_ATTEMPTS_DEFAULT, MAX_TRIALS, PlannedTrial,
    StrategySpec, Sweep, TRIAL_TIME_LIMIT_DEFAULT_S, sha256_hex,
};
pub use raster::{FigureError, encode_png, rasterize};
pub use report::{
    FIGURES_DIR, REPORT_FILE, ReportError, ReportOutput, RunStats, StrategyRow, TRIAL_RESULT_FILE, WorldRows,
    merge_trial_results, render_report, run_stats, summarize, world_table, write_report,
};
pub use report_slam::{LocalizationRow, WorldLocalization, localization_table, summarize_localization};
pub use result_line::{
    PROGRAM_VERSION, REPORTED_RPE_WINDOW_M, ResultStatus, SweepSetting, TrialMetrics, TrialResultLine,
    reproduce_command,
};
pub use results_store::{
    OpenReport, RESULTS_FILE, ResultsError, ResultsStore, TORN_FILE, TornTail, read_results,
};
pub use run_dir::{RunDir, TRIALS_DIR};
pub use run_setup::{
    EXPERIMENT_COPY_FILE, OpenedRun, RunOpenError, SessionBooks, WorldCheckError, check_worlds,
    keep_experiment_copy, open_run,
};
pub use session_log::{
    SESSIONS_FILE, SessionEvent, SessionRecord, append_session, read_sessions, unix_now_s,
};
pub use supervisor::{
    AttemptOutcome, Progress, ProgressEvent, ProgressObserver, SessionTotals, TrialExecutor, supervise,
};
pub use trial_attempt::{
    AttemptWriteError, TRIAL_CONFIG_FILE, TRIAL_RECORDING_FILE, finish_attempt, write_trial_result,
};
pub use work_queue::{Lease, WorkQueue};
