//! The supervisor's local executor: each attempt a child process `explore trial ...`, its output
//! in the trial's directory, killed at the time limit or on cancellation, and with its parent.

use super::attempt_failure::AttemptFailure;
use super::plan::{Experiment, PlannedTrial};
use super::report::TRIAL_RESULT_FILE;
use super::result_line::TrialResultLine;
use super::run_dir::RunDir;
use super::supervisor::{AttemptOutcome, TrialExecutor};
use crate::process::ChildProcess;
use std::fs::{self, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a running attempt looks at the supervisor's cancel flag (its child's exit is seen
/// when it happens).
const CANCEL_CHECK: Duration = Duration::from_millis(50);
/// The log of a trial's attempts (the child's stdout and stderr), in its directory.
pub const TRIAL_LOG_FILE: &str = "trial.log";

/// Where a child trial's nodes run: its `explore trial --deploy`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TrialDeploy {
    /// All nodes in the trial process.
    #[default]
    InProcess,
    /// One process per node, talking over Zenoh.
    Processes,
}

impl TrialDeploy {
    /// The `--deploy` value that selects it.
    pub fn flag(self) -> &'static str {
        match self {
            Self::InProcess => "in-process",
            Self::Processes => "processes",
        }
    }
}

/// Runs attempts as child processes of the `explore` binary `exe`: `explore trial --experiment
/// FILE --index I --out OUT/trials/I ...`, each appending its stdout and stderr to the trial's
/// [`TRIAL_LOG_FILE`].
#[derive(Debug, Clone)]
pub struct ChildTrials {
    /// The `explore` executable.
    pub exe: PathBuf,
    /// The experiment file the children read (an absolute path: they may run elsewhere).
    pub experiment: PathBuf,
    /// The file's SHA-256, which the children check (an edit during a run is noticed).
    pub sha256: String,
    /// The run's output directory; trial `I` writes to its `trials/I`.
    pub run: RunDir,
    /// An attempt is killed once it has run this long.
    pub time_limit: Duration,
    pub deploy: TrialDeploy,
    /// The Zenoh endpoint the children put their trials on (`publish = true`); none: they do not.
    pub publish_on: Option<String>,
}

fn failed(failure: AttemptFailure) -> AttemptOutcome {
    AttemptOutcome::Failed(failure)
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
    /// The trials of `experiment` (read from `file`) run by `exe`, writing under `out`, with the
    /// experiment's time limit.
    pub fn new(
        exe: PathBuf,
        file: PathBuf,
        experiment: &Experiment,
        out: PathBuf,
        deploy: TrialDeploy,
    ) -> Self {
        Self {
            exe,
            experiment: file,
            sha256: experiment.sha256.clone(),
            run: RunDir::new(out),
            time_limit: Duration::from_secs_f64(experiment.time_limit_s),
            deploy,
            publish_on: None,
        }
    }

    /// The same children, each putting its trial on the Zenoh network at `endpoint` as it runs:
    /// an in-process trial publishes there (`explore trial --publish --connect`), a deployed
    /// one's launcher and nodes join it (`--connect`).
    pub fn publishing_on(mut self, endpoint: impl Into<String>) -> Self {
        self.publish_on = Some(endpoint.into());
        self
    }

    /// The directory trial `index` writes to.
    pub fn trial_dir(&self, index: usize) -> PathBuf {
        self.run.trial(index)
    }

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
            .arg(self.deploy.flag())
            .arg("--quiet")
            .stdin(Stdio::null());
        if let Some(endpoint) = &self.publish_on {
            if self.deploy == TrialDeploy::InProcess {
                cmd.arg("--publish");
            }
            cmd.arg("--connect").arg(endpoint);
        }
        cmd
    }
}

impl TrialExecutor for ChildTrials {
    fn run_attempt(&self, trial: &PlannedTrial, attempt: u32, cancel: &AtomicBool) -> AttemptOutcome {
        let dir = self.trial_dir(trial.index);
        if let Err(e) = fs::create_dir_all(&dir) {
            return failed(AttemptFailure::File { action: "create", path: dir, message: e.to_string() });
        }
        let result_path = dir.join(TRIAL_RESULT_FILE);
        let _ = fs::remove_file(&result_path);
        let log_path = dir.join(TRIAL_LOG_FILE);
        let log = match OpenOptions::new().create(true).append(true).open(&log_path) {
            Ok(mut f) => {
                let _ = writeln!(f, "--- attempt {attempt} of trial {} ({})", trial.index, trial.key);
                f
            }
            Err(e) => {
                return failed(AttemptFailure::File {
                    action: "open",
                    path: log_path,
                    message: e.to_string(),
                });
            }
        };
        let log_start = log.metadata().map_or(0, |m| m.len());
        let (Ok(out), Ok(err)) = (log.try_clone(), log.try_clone()) else {
            return failed(AttemptFailure::LogNotShared);
        };
        let mut cmd = self.command(trial, attempt, &dir);
        cmd.stdout(out).stderr(err);
        let started = Instant::now();
        // The child dies with this slot thread (and so with the supervisor, even on SIGKILL), and
        // is killed and reaped when `child` is dropped: no attempt outlives its slot.
        let mut child = match ChildProcess::spawn(&mut cmd, rustix::process::Signal::KILL) {
            Ok(c) => c,
            Err(e) => return failed(AttemptFailure::Start { exe: self.exe.clone(), message: e.to_string() }),
        };
        let status = loop {
            let left = self.time_limit.saturating_sub(started.elapsed());
            match child.wait_timeout(left.min(CANCEL_CHECK)) {
                Ok(Some(status)) => break status,
                Ok(None) => {}
                Err(e) => return failed(AttemptFailure::Wait { message: e.to_string() }),
            }
            if cancel.load(Ordering::SeqCst) {
                return failed(AttemptFailure::Cancelled);
            }
            if started.elapsed() >= self.time_limit {
                drop(child);
                return failed(AttemptFailure::TimeLimit { limit_s: self.time_limit.as_secs_f64() });
            }
        };
        if !status.success() {
            let how = match (status.code(), status.signal()) {
                (Some(code), _) => format!("exited with status {code}"),
                (None, Some(sig)) => format!("was killed by signal {sig}"),
                _ => "ended abnormally".to_string(),
            };
            return failed(AttemptFailure::Exited { how, last_line: last_log_line(&log_path, log_start) });
        }
        let text = match fs::read_to_string(&result_path) {
            Ok(t) => t,
            Err(e) => return failed(AttemptFailure::NoResult { path: result_path, message: e.to_string() }),
        };
        match serde_json::from_str::<TrialResultLine>(&text) {
            Ok(mut line) => {
                line.trial_dir = Some(format!("trials/{}", trial.index));
                AttemptOutcome::Finished(Box::new(line))
            }
            Err(e) => failed(AttemptFailure::NotAResult { path: result_path, message: e.to_string() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ExperimentFile;

    fn children(text: &str, deploy: TrialDeploy) -> (ChildTrials, PlannedTrial) {
        let file = ExperimentFile::from_toml(text).expect("a file");
        let experiment = Experiment::resolve(&file, "ab".into(), Path::new(".")).expect("a plan");
        let trial = experiment.trials[0].clone();
        (ChildTrials::new("explore".into(), "e.toml".into(), &experiment, "out".into(), deploy), trial)
    }

    fn args(c: &ChildTrials, trial: &PlannedTrial) -> Vec<String> {
        let cmd = c.command(trial, 1, Path::new("out/trials/0"));
        cmd.get_args().map(|a| a.to_string_lossy().into_owned()).collect()
    }

    #[test]
    fn published_children_put_their_trials_on_the_endpoint_they_are_given() {
        let text =
            "name = \"p\"\nworlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 1\npublish = true\n";
        let (plain, trial) = children(text, TrialDeploy::InProcess);
        assert!(!args(&plain, &trial).iter().any(|a| a == "--publish" || a == "--connect"));
        let published = plain.publishing_on("tcp/127.0.0.1:7447");
        let a = args(&published, &trial);
        assert!(a.ends_with(&["--publish".into(), "--connect".into(), "tcp/127.0.0.1:7447".into()]), "{a:?}");
        // A deployed child's launcher and nodes join the network instead of a router of their own.
        let (deployed, trial) = children(text, TrialDeploy::Processes);
        let a = args(&deployed.publishing_on("tcp/h:1"), &trial);
        assert!(
            a.ends_with(&["--connect".into(), "tcp/h:1".into()]) && !a.contains(&"--publish".into()),
            "{a:?}"
        );
    }
}
