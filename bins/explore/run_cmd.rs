//! `explore run`: one trial, in this process.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::config::{TrialConfig, TrialFile, TrialOverrides};
use explore::launch::InProcessRun;
use explore::message::TrialStatus;
use explore::nodes::LocalizationMode;
use explore::output::{default_run_dir, start_line, status_line, summary_lines, write_trial_outputs};
use explore::runtime::{ProgressPace, ShowProgress, SimPace, TrialSetup};
use explore::trial_keys::default_trial_id;
use std::io::IsTerminal;
use std::path::PathBuf;

use crate::{load_world, parse_start};

#[derive(Args)]
pub struct RunArgs {
    /// World: a built-in name (cave, hospital, avz), gen:KIND:SEED (a generated floor plan, KIND
    /// one of office, corridor, loop, aliasing, clutter, hall), a map_server .yaml, or a
    /// world.toml [default: cave, or the config file's trial.world]
    #[arg(long)]
    pub world: Option<String>,
    /// Start pose "x_m,y_m,theta_deg" in the world frame, or "auto": the free cell farthest from
    /// any obstacle (ties: lowest cell index), heading 0 [default: the world's start pose; for a
    /// bare .yaml, as auto]
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Exploration strategy: random, closest, closest-rr (repetitive re-checking), closest-rr-seg
    /// (re-checking plus map segmentation), dt (decision-theoretic) [default: closest]
    #[arg(long)]
    pub strategy: Option<String>,
    /// dt: candidate poses per decision [default: 500]
    #[arg(long)]
    pub samples: Option<usize>,
    /// dt: λ of u(p) = I(p)·exp(−λ·L(p)), per metre of path [default: 0.2]
    #[arg(long, allow_hyphen_values = true)]
    pub lambda: Option<f64>,
    /// Localization: slam (ICP scan registration on noisy odometry) or truth (the simulator's
    /// pose) [default: slam]
    #[arg(long)]
    pub localization: Option<LocalizationMode>,
    /// Seed of the trial's random streams (sensor noise, odometry noise, strategy) [default: 1]
    #[arg(long)]
    pub seed: Option<u64>,
    /// Cap on simulated time in seconds; a trial that hits it ends with termination "time_cap"
    /// [default: 3600]
    #[arg(long, allow_hyphen_values = true)]
    pub sim_time_cap_s: Option<f64>,
    /// Trial configuration file (TOML; see config/trial.toml for every key and its default).
    /// Flags override the file
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory [default: runs/<world>-<strategy>-seed<seed>]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    /// Record the trial to this MCAP file (zstd chunks): Foxglove's schemas for the scan, the
    /// poses, /tf, the map, the status, the goal and the path, and the raw protocol messages (see
    /// PROTOCOL.md, "Recordings")
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Pace the trial for a person watching: FACTOR sim seconds per wall second (1 = real time,
    /// 10 = ten times faster); the result is the same [default: as fast as the CPU allows]
    #[arg(long, value_name = "FACTOR", allow_hyphen_values = true)]
    pub pace: Option<f64>,
    /// Serve a live view of the trial to Foxglove at ADDR (HOST:PORT; port 0: a free port, said at
    /// the start): its WebSocket protocol, the topics of a recording (see PROTOCOL.md,
    /// "Recordings"); the result is the same [default ADDR: 127.0.0.1:8765]
    #[cfg(feature = "foxglove")]
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Publish the in-process trial on Zenoh as a deployed trial is published (its keys, the
    /// launcher's token, its config and map), for `explore watch` and `explore monitor`; joins
    /// --connect or hosts a router at --listen [default: tcp/127.0.0.1:7447, or a free port]; the
    /// result is the same
    #[cfg(feature = "zenoh")]
    #[arg(long)]
    pub publish: bool,
    #[command(flatten)]
    pub deploy: crate::deploy_cmd::DeployArgs,
}

/// The trial that `explore run`'s flags and config file describe: its configuration, its checked
/// setup and its output directory.
pub fn resolve_run(args: &RunArgs) -> Result<(TrialConfig, TrialSetup, PathBuf)> {
    let mut file = match &args.config {
        Some(path) => TrialFile::read(path).with_context(|| format!("--config {}", path.display()))?,
        None => TrialFile::default(),
    };
    let overrides = TrialOverrides {
        world: args.world.clone(),
        strategy: args.strategy.clone(),
        localization: args.localization,
        seed: args.seed,
        sim_time_cap_s: args.sim_time_cap_s,
        samples: args.samples,
        lambda: args.lambda,
    };
    overrides.apply_to(&mut file)?;
    let cli_start = args.start.as_deref().map(parse_start).transpose()?;
    let config = TrialConfig::resolve(&file).context("invalid configuration")?;
    let (world, start) = load_world(&config.world, cli_start.or(config.start))?;
    let setup = TrialSetup::new(world, start, &config).context("--start")?;
    let out = args.out.clone().unwrap_or_else(|| default_run_dir(&config));

    Ok((config, setup, out))
}

pub fn run(args: RunArgs) -> Result<()> {
    let (config, setup, out) = resolve_run(&args)?;
    let interactive = std::io::stderr().is_terminal();
    if !args.quiet {
        tell!("{}", start_line(&config, &setup));
    }
    let sim_pace = args.pace.map(SimPace::new).transpose().context("--pace")?;
    if sim_pace.is_some() && args.deploy.deploy == crate::deploy_cmd::DeployMode::Processes {
        bail!("--pace paces an in-process trial; it does not work with --deploy processes yet");
    }
    let mut pace = ProgressPace::new(interactive);
    let redrawn = crate::progress_ui::StatusLine::new(interactive && !args.quiet)?;
    let progress = |s: &TrialStatus| {
        if let Some(p) = &sim_pace {
            p.hold(s.sim_time_s);
        }
        let Some(show) = pace.show(s).filter(|_| !args.quiet) else { return };
        let line = status_line(s);
        match show {
            ShowProgress::Redraw { last } => redrawn.redraw(line, last),
            ShowProgress::Log => tell!("{line}"),
        }
    };
    let in_process = args.deploy.deploy == crate::deploy_cmd::DeployMode::InProcess;
    if args.record.is_some() && !in_process {
        bail!("--record records an in-process trial; it does not work with --deploy processes yet");
    }
    #[cfg(feature = "foxglove")]
    if args.foxglove.is_some() && !in_process {
        bail!("--foxglove serves an in-process trial; it does not work with --deploy processes yet");
    }
    #[cfg(feature = "zenoh")]
    if args.publish && !in_process {
        bail!("--publish publishes an in-process trial; a --deploy processes trial is on Zenoh already");
    }
    if !in_process {
        let result = crate::deploy_cmd::run_processes(&args.deploy, &config, &setup, &out, progress)?;
        return report(&out, &result, None);
    }
    let trial = args.deploy.trial.clone().unwrap_or_else(|| default_trial_id(&config));
    let mut run = InProcessRun::new(&config, &setup, &trial, &args.deploy.robot);
    #[cfg(feature = "zenoh")]
    if args.publish {
        crate::deploy_cmd::publish(&mut run, &args.deploy, &trial)?;
    }
    if let Some(path) = &args.record {
        run.record(path).with_context(|| format!("--record {}", path.display()))?;
    }
    #[cfg(feature = "foxglove")]
    if let Some(address) = &args.foxglove {
        tell!("foxglove: serving {}", run.serve_foxglove(address).context("--foxglove")?);
    }
    let outcome = run.run(progress);
    #[cfg(feature = "zenoh")]
    if let Some(published) = outcome.published.filter(|_| !args.quiet) {
        tell!(
            "zenoh: stopped publishing ({} messages, {} queries answered)",
            published.messages,
            published.queries_answered
        );
    }
    #[cfg(feature = "foxglove")]
    if let Some(served) = outcome.served.filter(|_| !args.quiet) {
        tell!("foxglove: stopped serving ws://{} ({} messages sent)", served.address, served.messages);
    }
    report(&out, &outcome.result, outcome.recording)
}

/// Writes the trial's files and prints its summary, then the recording's.
fn report(
    out: &std::path::Path,
    result: &explore::runtime::TrialResult,
    recording: Option<Result<explore::recording::RecordingSummary, explore::recording::RecordingError>>,
) -> Result<()> {
    let files = write_trial_outputs(out, result).context("writing results")?;
    for line in summary_lines(&result.summary) {
        say!("{line}");
    }
    for f in files {
        say!("wrote            {}", f.display());
    }
    if let Some(recorded) = recording {
        let r = recorded.context("--record: the trial's files are written, the recording is not")?;
        say!("recorded         {} ({} messages, {} bytes)", r.path.display(), r.messages, r.bytes);
    }
    Ok(())
}
