//! `explore experiment`: the supervisor. Runs every trial of an experiment file on N local
//! workers, each trial as a child process (`explore trial ...`), retries crashed or timed-out
//! attempts, and appends each result once to DIR/results.jsonl.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment::{
    ChildTrials, EXPERIMENT_COPY_FILE, Experiment, MissingReason, RESULTS_FILE, ResultStatus, ResultsStore,
    SessionBooks, check_worlds, keep_experiment_copy, missing_trials, supervise,
};
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use crate::deploy_cmd::DeployMode;
use crate::progress_ui::Ui;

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
    /// tcp/0.0.0.0:7447 (port 0: one the system picks, printed at the start); with it, --workers
    /// may be 0 (only remote workers run trials)
    #[arg(long)]
    pub listen: Option<String>,
    /// Zenoh configuration file (JSON5) for serving remote workers; --listen overrides its endpoints
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Seconds of silence after which a remote worker's link counts as lost and its trial is
    /// leased again (Zenoh's link lease) [default: 10]
    #[arg(long)]
    pub link_lease_s: Option<f64>,
}

impl ExperimentArgs {
    #[cfg(feature = "zenoh")]
    fn listen_session(&self) -> Result<explore::transport::SessionOptions> {
        let mut options =
            explore::experiment_remote::listen_options(self.listen.as_deref(), self.zenoh_config.as_deref());
        options.link_lease =
            self.link_lease_s.map(|s| crate::seconds_flag("--link-lease-s", s)).transpose()?;
        options.zenoh_config()?;
        Ok(options)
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
    use explore::experiment_remote::{RemoteOptions, RemoteSupervisor};
    let file_bytes = fs::read(&args.file).with_context(|| args.file.display().to_string())?;
    let session = args.listen_session()?;
    let local = (workers > 0).then(|| (Box::new(local) as _, workers));
    let described = session.describe();
    let options = RemoteOptions { session, file_bytes, out: out.to_path_buf() };
    let remote = RemoteSupervisor::start(experiment, options, local)
        .with_context(|| format!("serving remote workers ({described})"))?;
    let on = match remote.listening() {
        [] => described,
        bound => format!("listen {}", bound.join(",")),
    };
    tell!(
        "serving remote workers on {on} (explore worker --connect ...); experiment key {}",
        remote.keys().root()
    );
    let session = remote.run(store, ui);
    tell!("remote workers: {}", session.stats);
    Ok(session.totals?)
}

/// The Zenoh endpoint the trials of a `publish = true` experiment are put on: the remote
/// workers' (`--listen`), or a router this process hosts on loopback for the experiment (then
/// returned with its runtime, to keep).
#[cfg(feature = "zenoh")]
fn publish_router(
    args: &ExperimentArgs,
    remote: bool,
    local_workers: usize,
) -> Result<(Option<(tokio::runtime::Runtime, zenoh::Session)>, String)> {
    use explore::transport::{RouterEndpoint, open_trial_session, zenoh_runtime};
    if remote {
        let listen = args.listen.clone().with_context(|| {
            format!(
                "{}: publish = true with --zenoh-config needs --listen, the endpoint the trials publish on",
                args.file.display()
            )
        })?;
        if listen.ends_with(":0") && local_workers > 0 {
            bail!(
                "{}: publish = true with local workers needs --listen with a port (its trials connect to it before it is bound), not {listen}",
                args.file.display()
            );
        }
        return Ok((None, listen));
    }
    let runtime = zenoh_runtime().context("starting the tokio runtime")?;
    let (session, endpoint) = runtime
        .block_on(open_trial_session(&RouterEndpoint::EmbeddedLoopback, None, None))
        .context("publish = true: hosting the trials' Zenoh router")?;
    Ok((Some((runtime, session)), endpoint))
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
        experiment.trials.iter().for_each(|t| say!("{}\t{}", t.index, t.key));
        return Ok(());
    }
    let out = args.out.clone().unwrap_or_else(|| Path::new("runs").join(&experiment.name));
    if args.missing {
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
        args.listen_session()?;
    }
    #[cfg(not(feature = "zenoh"))]
    if args.deploy == DeployMode::Processes {
        bail!("--deploy processes: this build has no Zenoh support (build with the default `zenoh` feature)");
    }
    if experiment.record && args.deploy == DeployMode::Processes {
        bail!(
            "{}: record = true records in-process trials; --deploy processes does not record yet",
            args.file.display()
        );
    }
    check_worlds(&experiment)?;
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
    let file_bytes = fs::read(&args.file).with_context(|| args.file.display().to_string())?;
    keep_experiment_copy(&out, &file_bytes).with_context(|| {
        format!("copying the experiment file to {}", out.join(EXPERIMENT_COPY_FILE).display())
    })?;
    let pending = experiment.trials.len() - store.results().len();
    tell!(
        "experiment {}: {} trials ({} to run), {workers} workers, results in {}",
        experiment.name,
        experiment.trials.len(),
        pending,
        out.join(RESULTS_FILE).display()
    );
    let books = SessionBooks::start(&out, workers, pending)?;
    let exe = std::env::current_exe().context("locating the explore binary")?;
    let file = fs::canonicalize(&args.file).with_context(|| args.file.display().to_string())?;
    #[cfg_attr(not(feature = "zenoh"), allow(unused_mut))]
    let mut executor = ChildTrials::new(exe, file, &experiment, out.clone(), args.deploy.into());
    // `publish = true`: the trials go on the remote workers' network, or on a router of ours.
    #[cfg(feature = "zenoh")]
    let _router = match experiment.publish {
        true => {
            let (router, endpoint) = publish_router(&args, remote, workers)?;
            match endpoint.ends_with(":0") {
                true => tell!("zenoh: the trials are published on the workers' network while they run"),
                false => tell!(
                    "zenoh: the trials are published on {endpoint} while they run (explore monitor --connect {endpoint})"
                ),
            }
            executor = executor.publishing_on(endpoint);
            router
        }
        false => None,
    };
    #[cfg(not(feature = "zenoh"))]
    if experiment.publish {
        bail!(
            "{}: publish = true: this build has no Zenoh support (build with the default `zenoh` feature)",
            args.file.display()
        );
    }
    let mut ui = Ui::new(!args.quiet && std::io::stderr().is_terminal())?;
    let totals = match remote {
        #[cfg(feature = "zenoh")]
        true => serve_remote(&args, &experiment, &out, executor, workers, &mut store, &mut ui),
        #[cfg(not(feature = "zenoh"))]
        true => Err(anyhow::anyhow!(
            "--listen: this build has no Zenoh support (build with the default `zenoh` feature)"
        )),
        false => supervise(&experiment, &mut store, &executor, workers, &mut ui).map_err(Into::into),
    };
    ui.finish();
    let totals = totals?;
    books.end(&totals)?;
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
