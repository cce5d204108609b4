//! `explore experiment`: the supervisor. Runs every trial of an experiment file on N local
//! workers, each trial as a child process (`explore trial ...`), retries crashed or timed-out
//! attempts, and appends each result once to DIR/results.jsonl.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment::{
    ChildTrials, Experiment, MissingReason, OpenedRun, RunDir, missing_trials, open_run, supervise,
};
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;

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
        let lease = self.link_lease_s.map(|s| crate::seconds_flag("--link-lease-s", s)).transpose()?;
        let (listen, config) = (self.listen.as_deref(), self.zenoh_config.as_deref());
        Ok(explore::experiment_remote::listen_options(listen, config, lease)?)
    }
}

/// Runs the experiment on remote workers (and `workers` local ones) over Zenoh.
#[cfg(feature = "zenoh")]
fn serve_remote(
    args: &ExperimentArgs,
    experiment: &Experiment,
    out: &RunDir,
    local: ChildTrials,
    workers: usize,
    store: &mut explore::experiment::ResultsStore,
    ui: &mut Ui,
) -> Result<explore::experiment::SessionTotals> {
    use explore::experiment_remote::{RemoteOptions, RemoteSupervisor};
    let file_bytes = fs::read(&args.file).with_context(|| args.file.display().to_string())?;
    let session = args.listen_session()?;
    let local = (workers > 0).then(|| (Box::new(local) as _, workers));
    let described = session.describe();
    let options = RemoteOptions { session, file_bytes, out: out.root().into() };
    let remote = RemoteSupervisor::start(experiment, options, local)
        .with_context(|| format!("serving remote workers ({described})"))?;
    tell!(
        "serving remote workers on {} (explore worker --connect ...); experiment key {}",
        remote.serving_on(),
        remote.keys().root()
    );
    let session = remote.run(store, ui);
    tell!("remote workers: {}", session.stats);
    Ok(session.totals?)
}

/// `--missing`: the indices on stdout, the reasons other than "no result" and a count on stderr.
fn print_missing(experiment: &Experiment, out: &RunDir) -> Result<()> {
    let missing = missing_trials(experiment, out.root())?;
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
        out.trials().display()
    );
    Ok(())
}

pub fn experiment(args: ExperimentArgs) -> Result<()> {
    let experiment = Experiment::load(&args.file)?;
    if args.list {
        experiment.trials.iter().for_each(|t| say!("{}\t{}", t.index, t.key));
        return Ok(());
    }
    let out = args.out.clone().map_or_else(|| RunDir::default_for(&experiment.name), RunDir::new);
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
    if let Some(what) = [
        (args.deploy == DeployMode::Processes, "--deploy processes"),
        (remote, "--listen"),
        (experiment.publish, "publish = true"),
    ]
    .into_iter()
    .find_map(|(asked, what)| asked.then_some(what))
    {
        bail!("{what}: this build has no Zenoh support (build with the default `zenoh` feature)");
    }
    experiment.check_deploy(args.deploy.into()).with_context(|| args.file.display().to_string())?;
    let file_bytes = fs::read(&args.file).with_context(|| args.file.display().to_string())?;
    let OpenedRun { mut store, warnings, books, pending } =
        open_run(&experiment, &out, &file_bytes, args.resume, workers)?;
    warnings.iter().for_each(|w| tell!("warning: {w}"));
    tell!(
        "experiment {}: {} trials ({pending} to run), {workers} workers, results in {}",
        experiment.name,
        experiment.trials.len(),
        out.results().display()
    );
    let exe = std::env::current_exe().context("locating the explore binary")?;
    let file = fs::canonicalize(&args.file).with_context(|| args.file.display().to_string())?;
    #[cfg_attr(not(feature = "zenoh"), allow(unused_mut))]
    let mut executor = ChildTrials::new(exe, file, &experiment, out.root().into(), args.deploy.into());
    // `publish = true`: the trials go on the remote workers' network, or on a router of ours.
    #[cfg(feature = "zenoh")]
    let _network = match experiment.publish {
        true => {
            let network =
                explore::launch::TrialsNetwork::for_experiment(remote, args.listen.as_deref(), workers)
                    .with_context(|| args.file.display().to_string())?;
            tell!("{}", network.announcement());
            executor = executor.publishing_on(network.endpoint.clone());
            Some(network)
        }
        false => None,
    };
    let mut ui = Ui::new(!args.quiet && std::io::stderr().is_terminal())?;
    let totals = match remote {
        #[cfg(feature = "zenoh")]
        true => serve_remote(&args, &experiment, &out, executor, workers, &mut store, &mut ui),
        _ => supervise(&experiment, &mut store, &executor, workers, &mut ui).map_err(anyhow::Error::from),
    };
    ui.finish();
    let totals = totals?;
    books.end(&totals)?;
    let complete = store.results().len() == experiment.trials.len();
    tell!("{}", totals.summary_line(&store, experiment.trials.len()));
    drop(store);
    if complete && !args.no_report {
        crate::report_cmd::report(crate::report_cmd::ReportArgs { dir: out.root().into() })?;
    } else if !complete {
        tell!(
            "Resume with: explore experiment {} --out {} --resume",
            args.file.display(),
            out.root().display()
        );
    }
    Ok(())
}
