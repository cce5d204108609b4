//! `explore experiment`: the supervisor. Runs every trial of an experiment file on N local
//! workers, each trial as a child process (`explore trial ...`), retries crashed or timed-out
//! attempts, and appends each result once to DIR/results.jsonl.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment::{
    AttemptOutcome, Experiment, MissingReason, PlannedTrial, Progress, ProgressEvent, ProgressObserver,
    RESULTS_FILE, ResultStatus, ResultsStore, SessionEvent, SessionRecord, TRIAL_RESULT_FILE, TrialExecutor,
    TrialResultLine, append_session, missing_trials, supervise, unix_now_s,
};
use explore::runtime::TrialSetup;
use explore::world::StartPose;
use std::collections::BTreeSet;
use std::fs::{self, OpenOptions};
use std::io::{IsTerminal, Read, Seek, SeekFrom, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::deploy_cmd::DeployMode;
use crate::load_world;
use crate::trial_cmd::deploy_flag;

/// How often a worker checks its child for exit, time limit and cancellation.
const CHILD_POLL: Duration = Duration::from_millis(20);
/// How often the progress bar is redrawn at most.
const REDRAW_PERIOD: Duration = Duration::from_millis(200);
/// The log of a trial's attempts (the child's stdout and stderr), in its directory.
const TRIAL_LOG_FILE: &str = "trial.log";

#[derive(Args)]
pub struct ExperimentArgs {
    /// Experiment file (TOML; see config/experiments/)
    pub file: PathBuf,
    /// Trials run in parallel [default: the number of cores]
    #[arg(long)]
    pub workers: Option<usize>,
    /// Output directory: results.jsonl, sessions.jsonl, trials/<index>/ [default: runs/<experiment name>]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue a run in DIR: run only the trials without a result
    #[arg(long)]
    pub resume: bool,
    /// Plain log lines instead of a progress bar
    #[arg(long)]
    pub quiet: bool,
    /// How each trial's nodes run: in-process, or processes (four node processes over Zenoh)
    #[arg(long, value_enum, default_value_t = DeployMode::InProcess)]
    pub deploy: DeployMode,
    /// Print the trials (index and key) and exit
    #[arg(long)]
    pub list: bool,
    /// Print the indices of the trials without a valid DIR/trials/<index>/result.json, one per
    /// line, and exit (for resubmitting only those to a batch scheduler; why each is missing
    /// goes to stderr)
    #[arg(long, conflicts_with_all = ["list", "resume"])]
    pub missing: bool,
    /// Do not write DIR/report.md and DIR/figures/ when every trial has a result
    #[arg(long)]
    pub no_report: bool,
    /// Also serve remote workers (`explore worker --connect ...`) on this Zenoh endpoint, e.g.
    /// tcp/0.0.0.0:7447; with it, --workers may be 0 (only remote workers run trials)
    #[arg(long)]
    pub listen: Option<String>,
    /// Zenoh configuration file (JSON5) for serving remote workers; --listen overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
}

/// Kills and reaps its child when dropped, so no attempt outlives its worker.
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Runs attempts as child processes of this binary: `explore trial --experiment FILE --index I
/// --out DIR/trials/I`.
pub(crate) struct ChildTrials {
    pub(crate) exe: PathBuf,
    pub(crate) experiment: PathBuf,
    pub(crate) sha256: String,
    pub(crate) out: PathBuf,
    pub(crate) time_limit: Duration,
    pub(crate) deploy: DeployMode,
}

fn failed(reason: impl Into<String>) -> AttemptOutcome {
    AttemptOutcome::Failed { reason: reason.into() }
}

/// The last non-empty line the child wrote after byte `from` of its log.
fn last_log_line(path: &Path, from: u64) -> Option<String> {
    let mut f = fs::File::open(path).ok()?;
    f.seek(SeekFrom::Start(from)).ok()?;
    let mut text = String::new();
    f.take(1 << 20).read_to_string(&mut text).ok()?;
    text.lines().rev().find(|l| !l.trim().is_empty()).map(|l| l.trim().to_string())
}

impl ChildTrials {
    fn command(&self, trial: &PlannedTrial, attempt: u32, dir: &Path) -> Command {
        let mut cmd = Command::new(&self.exe);
        cmd.arg("trial")
            .arg("--experiment")
            .arg(&self.experiment)
            .arg("--index")
            .arg(trial.index.to_string())
            .arg("--attempt")
            .arg(attempt.to_string())
            .arg("--expect-sha256")
            .arg(&self.sha256)
            .arg("--out")
            .arg(dir)
            .arg("--deploy")
            .arg(deploy_flag(self.deploy))
            .arg("--quiet")
            .stdin(Stdio::null());
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: between fork and exec the closure calls only async-signal-safe functions
        // (prctl, getppid, _exit) and allocates nothing.
        unsafe {
            cmd.pre_exec(move || {
                // The child dies with its worker thread (and so with the supervisor, even on
                // SIGKILL); if the parent is already gone, stop right here.
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        cmd
    }
}

impl TrialExecutor for ChildTrials {
    fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool) -> AttemptOutcome {
        let dir = self.out.join("trials").join(trial.index.to_string());
        if let Err(e) = fs::create_dir_all(&dir) {
            return failed(format!("cannot create {}: {e}", dir.display()));
        }
        let result_path = dir.join(TRIAL_RESULT_FILE);
        let _ = fs::remove_file(&result_path);
        let log_path = dir.join(TRIAL_LOG_FILE);
        let log = match OpenOptions::new().create(true).append(true).open(&log_path) {
            Ok(mut f) => {
                let _ = writeln!(f, "--- attempt {attempt} of trial {} ({})", trial.index, trial.key);
                f
            }
            Err(e) => return failed(format!("cannot open {}: {e}", log_path.display())),
        };
        let log_start = log.metadata().map_or(0, |m| m.len());
        let (Ok(out), Ok(err)) = (log.try_clone(), log.try_clone()) else {
            return failed("cannot share the trial log with the child");
        };
        let mut cmd = self.command(trial, attempt, &dir);
        cmd.stdout(out).stderr(err);
        let started = Instant::now();
        let mut child = match cmd.spawn() {
            Ok(c) => ChildGuard(c),
            Err(e) => return failed(format!("cannot start {}: {e}", self.exe.display())),
        };
        let status = loop {
            match child.0.try_wait() {
                Ok(Some(status)) => break status,
                Ok(None) => {}
                Err(e) => return failed(format!("cannot wait for the trial process: {e}")),
            }
            if cancel.load(Ordering::SeqCst) {
                return failed("cancelled");
            }
            if started.elapsed() >= self.time_limit {
                drop(child);
                return failed(format!(
                    "exceeded the time limit of {} s and was killed",
                    self.time_limit.as_secs_f64()
                ));
            }
            std::thread::sleep(CHILD_POLL);
        };
        if !status.success() {
            let how = match (status.code(), status.signal()) {
                (Some(code), _) => format!("exited with status {code}"),
                (None, Some(sig)) => format!("was killed by signal {sig}"),
                _ => "ended abnormally".to_string(),
            };
            let last = last_log_line(&log_path, log_start).map_or(String::new(), |l| format!(": {l}"));
            return failed(format!("the trial process {how}{last}"));
        }
        let text = match fs::read_to_string(&result_path) {
            Ok(t) => t,
            Err(e) => return failed(format!("the trial process wrote no {}: {e}", result_path.display())),
        };
        match serde_json::from_str::<TrialResultLine>(&text) {
            Ok(mut line) => {
                line.trial_dir = Some(format!("trials/{}", trial.index));
                AttemptOutcome::Finished(Box::new(line))
            }
            Err(e) => failed(format!("{} is not a trial result: {e}", result_path.display())),
        }
    }
}

/// The progress bar on a terminal, plain log lines otherwise.
struct Ui {
    interactive: bool,
    last_draw: Instant,
    bar_shown: bool,
}

fn fmt_eta(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

impl Ui {
    fn bar(p: &Progress) -> String {
        let finished = p.done + p.failed;
        let width = 30;
        let filled = (finished * width).checked_div(p.total).unwrap_or(width).min(width);
        let eta = p.eta_s().map_or("--".into(), fmt_eta);
        format!(
            "[{}{}] {finished}/{} done, {} running, {} failed, {} retried, ETA {eta}",
            "#".repeat(filled),
            "-".repeat(width - filled),
            p.total,
            p.running,
            p.failed,
            p.retries
        )
    }

    fn log(&mut self, line: &str, p: &Progress) {
        let mut err = std::io::stderr().lock();
        if self.interactive {
            let _ = write!(err, "\r\x1b[2K{line}\n{}", Self::bar(p));
            self.bar_shown = true;
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    fn redraw(&mut self, p: &Progress) {
        if self.interactive && self.last_draw.elapsed() >= REDRAW_PERIOD {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[2K{}", Self::bar(p));
            let _ = err.flush();
            self.bar_shown = true;
            self.last_draw = Instant::now();
        }
    }

    fn finish(&mut self) {
        if self.bar_shown {
            tell!();
        }
    }
}

impl ProgressObserver for Ui {
    fn on_event(&mut self, event: &ProgressEvent<'_>, p: &Progress) {
        let count = format!("[{}/{}]", p.done + p.failed, p.total);
        match event {
            ProgressEvent::Recorded { line } => {
                let text = match (line.status, &line.summary) {
                    (ResultStatus::Ok, Some(s)) => format!(
                        "{count} ok     {} {}: {:.2} m, coverage {:.3}, {} (attempt {})",
                        line.index, line.key, s.path_length_m, s.coverage, s.termination, line.attempts
                    ),
                    _ => format!(
                        "{count} FAILED {} {} after {} attempts: {}",
                        line.index,
                        line.key,
                        line.attempts,
                        line.reason.as_deref().unwrap_or("")
                    ),
                };
                if !self.interactive || line.status == ResultStatus::Failed {
                    self.log(&text, p);
                } else {
                    self.redraw(p);
                }
            }
            ProgressEvent::Retrying { trial, attempt, reason } => self.log(
                &format!("{count} retry  {} {} after attempt {attempt}: {reason}", trial.index, trial.key),
                p,
            ),
            ProgressEvent::Rejected { index, reason } => {
                self.log(&format!("{count} rejected an outcome handed back for trial {index}: {reason}"), p)
            }
            ProgressEvent::Started { .. } | ProgressEvent::Tick => self.redraw(p),
        }
    }
}

/// Runs the experiment on remote workers (and `workers` local ones) over Zenoh.
#[cfg(feature = "zenoh")]
fn serve_remote(
    args: &ExperimentArgs,
    experiment: &Experiment,
    out: &Path,
    local: ChildTrials,
    workers: usize,
    store: &mut ResultsStore,
    ui: &mut Ui,
) -> Result<explore::experiment::SessionTotals> {
    crate::worker_cmd::serve_remote(
        crate::worker_cmd::ServeArgs {
            file: &args.file,
            listen: args.listen.as_deref(),
            zenoh_config: args.zenoh_config.as_deref(),
            out,
        },
        experiment,
        (workers > 0).then(|| (Box::new(local) as Box<dyn TrialExecutor + Send>, workers)),
        store,
        ui,
    )
}

#[cfg(not(feature = "zenoh"))]
fn serve_remote(
    _args: &ExperimentArgs,
    _experiment: &Experiment,
    _out: &Path,
    _local: ChildTrials,
    _workers: usize,
    _store: &mut ResultsStore,
    _ui: &mut Ui,
) -> Result<explore::experiment::SessionTotals> {
    bail!("--listen: this build has no Zenoh support (build with the default `zenoh` feature)")
}

/// Loads each world of the experiment once and checks its start pose, so a bad world fails the
/// whole run up front rather than every trial three times.
fn check_worlds(experiment: &Experiment) -> Result<()> {
    let mut seen = BTreeSet::new();
    for t in &experiment.trials {
        let start_key = t.config.start.map(|s| match s {
            StartPose::Auto => None,
            StartPose::At(p) => Some((p.x_m.to_bits(), p.y_m.to_bits())),
        });
        if seen.insert((t.config.world.clone(), start_key)) {
            let (world, start) = load_world(&t.config.world, t.config.start)
                .with_context(|| format!("world '{}'", t.world))?;
            TrialSetup::new(world, start, &t.config).with_context(|| format!("world '{}'", t.world))?;
        }
    }
    Ok(())
}

/// `--missing`: the indices on stdout, the reasons other than "no result" and a count on stderr.
fn print_missing(experiment: &Experiment, out: &Path) -> Result<()> {
    let missing = missing_trials(experiment, out)?;
    let mut stdout = std::io::stdout().lock();
    for m in &missing {
        writeln!(stdout, "{}", m.index)?;
        if m.reason != MissingReason::NoResult {
            tell!("trial {} ({}): {}", m.index, m.key, m.reason);
        }
    }
    tell!(
        "{} of {} trials of {} have no valid result in {}",
        missing.len(),
        experiment.trials.len(),
        experiment.name,
        out.join("trials").display()
    );
    Ok(())
}

pub fn experiment(args: ExperimentArgs) -> Result<()> {
    let experiment = Experiment::load(&args.file)?;
    if args.list {
        for t in &experiment.trials {
            say!("{}\t{}", t.index, t.key);
        }
        return Ok(());
    }
    if args.missing {
        let out = args.out.clone().unwrap_or_else(|| Path::new("runs").join(&experiment.name));
        return print_missing(&experiment, &out);
    }
    let remote = args.listen.is_some() || args.zenoh_config.is_some();
    let workers = match args.workers {
        Some(0) if !remote => bail!("--workers must be at least 1 (or 0 with --listen: remote workers only)"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    #[cfg(feature = "zenoh")]
    if remote {
        crate::worker_cmd::check_endpoints(args.listen.as_deref(), args.zenoh_config.as_deref())?;
    }
    if args.deploy == DeployMode::Processes {
        // Forwarded to `explore trial`, which does not have the process deployment yet.
        bail!(
            "--deploy processes: the Zenoh process deployment is not available in this build yet; use --deploy in-process"
        );
    }
    check_worlds(&experiment)?;
    let out = args.out.clone().unwrap_or_else(|| Path::new("runs").join(&experiment.name));
    let (mut store, opened) = ResultsStore::open(&out, Some(&experiment.sha256), args.resume)?;
    if let Some(torn) = &opened.torn_tail {
        tell!(
            "warning: {} ended in a torn line (line {}, {} bytes, from an interrupted write); cut it off (kept in {}) and its trial runs again",
            store.path().display(),
            torn.line,
            torn.bytes,
            torn.saved_to.display()
        );
    }
    if !opened.duplicates.is_empty() {
        tell!(
            "warning: {} holds trials {:?} more than once; the first result of each is used",
            store.path().display(),
            opened.duplicates
        );
    }
    let copy = out.join("experiment.toml");
    if !copy.exists() {
        let tmp = out.join(".experiment.toml.tmp");
        fs::copy(&args.file, &tmp)
            .and_then(|_| fs::rename(&tmp, &copy))
            .with_context(|| format!("copying the experiment file to {}", copy.display()))?;
    }
    let pending = experiment.trials.len() - store.results().len();
    let interactive = !args.quiet && std::io::stderr().is_terminal();
    tell!(
        "experiment {}: {} trials ({} to run), {workers} workers, results in {}",
        experiment.name,
        experiment.trials.len(),
        pending,
        out.join(RESULTS_FILE).display()
    );
    let record = |event, completed, failed, retries, wall_time_s| SessionRecord {
        event,
        unix_s: unix_now_s(),
        workers,
        pending,
        completed,
        failed,
        retries,
        wall_time_s,
    };
    append_session(&out, &record(SessionEvent::Start, 0, 0, 0, None))?;
    let executor = ChildTrials {
        exe: std::env::current_exe().context("locating the explore binary")?,
        experiment: fs::canonicalize(&args.file).with_context(|| args.file.display().to_string())?,
        sha256: experiment.sha256.clone(),
        out: out.clone(),
        time_limit: Duration::from_secs_f64(experiment.time_limit_s),
        deploy: args.deploy,
    };
    let mut ui = Ui { interactive, last_draw: Instant::now() - REDRAW_PERIOD, bar_shown: false };
    let totals = if remote {
        serve_remote(&args, &experiment, &out, executor, workers, &mut store, &mut ui)
    } else {
        supervise(&experiment, &mut store, &executor, workers, &mut ui).map_err(Into::into)
    };
    ui.finish();
    let totals = totals?;
    append_session(
        &out,
        &record(SessionEvent::End, totals.completed, totals.failed, totals.retries, Some(totals.wall_time_s)),
    )?;
    let failed_total = store.results().values().filter(|l| l.status == ResultStatus::Failed).count();
    let complete = store.results().len() == experiment.trials.len();
    tell!(
        "{} trials ok, {} failed, {} retries in {:.1} s this session; {} of {} trials have a result ({} failed).",
        totals.completed,
        totals.failed,
        totals.retries,
        totals.wall_time_s,
        store.results().len(),
        experiment.trials.len(),
        failed_total,
    );
    drop(store);
    if complete && !args.no_report {
        crate::report_cmd::report(crate::report_cmd::ReportArgs { dir: out.clone() })?;
    } else if !complete {
        tell!("Resume with: explore experiment {} --out {} --resume", args.file.display(), out.display());
    }
    Ok(())
}
