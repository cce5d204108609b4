//! `explore run`: one trial, in this process.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::config::{TrialConfig, TrialFile};
use explore::message::TrialStatus;
use explore::nodes::LocalizationMode;
use explore::output::{default_run_dir, summary_lines, write_trial_outputs};
#[cfg(feature = "foxglove")]
use explore::recording::FoxgloveLive;
use explore::recording::McapRecorder;
use explore::runtime::{
    ObserverFanOut, ProgressPace, ShowProgress, SimPace, TickMessages, TickObserver, TrialSetup,
    run_trial_observed,
};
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
    pub localization: Option<String>,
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
    let t = &mut file.trial;
    t.world = args.world.clone().or(t.world.take());
    t.strategy = args.strategy.clone().or(t.strategy.take());
    if let Some(l) = &args.localization {
        l.parse::<LocalizationMode>().map_err(|e| anyhow::anyhow!("--localization: {e}"))?;
        file.localization.mode = Some(l.clone());
    }
    t.seed = args.seed.or(t.seed);
    if let Some(cap) = args.sim_time_cap_s {
        if !(cap.is_finite() && cap > 0.0) {
            bail!("--sim-time-cap-s must be a positive number of seconds, got {cap}");
        }
        t.sim_time_cap_s = Some(cap);
    }
    if let Some(n) = args.samples {
        if n == 0 {
            bail!("--samples must be at least 1, got 0");
        }
        file.dt.samples = Some(n);
    }
    if let Some(l) = args.lambda {
        if !(l.is_finite() && l >= 0.0) {
            bail!("--lambda must be a non-negative number, got {l}");
        }
        file.dt.lambda = Some(l);
    }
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
        tell!(
            "exploring {} with {} and {} localization (seed {}) from ({:.2}, {:.2}, {:.0}°); {} reachable free cells to cover",
            config.world,
            config.strategy,
            config.localization.mode,
            config.seed,
            setup.start.x_m,
            setup.start.y_m,
            setup.start.theta_rad.to_degrees(),
            setup.coverage_reference.cell_count()
        );
    }
    let sim_pace = args.pace.map(SimPace::new).transpose().context("--pace")?;
    if sim_pace.is_some() && args.deploy.deploy == crate::deploy_cmd::DeployMode::Processes {
        bail!("--pace paces an in-process trial; it does not work with --deploy processes yet");
    }
    let mut pace = ProgressPace::new(interactive);
    let status_line = crate::progress_ui::StatusLine::new(interactive && !args.quiet)?;
    let progress = |s: &TrialStatus| {
        if let Some(p) = &sim_pace {
            p.hold(s.sim_time_s);
        }
        let Some(show) = pace.show(s).filter(|_| !args.quiet) else { return };
        let line = format!(
            "tick {:>6}  sim {:>7.1} s  path {:>7.2} m  goals {:>4}  coverage {:>5.3}  failed registrations {}",
            s.tick, s.sim_time_s, s.path_length_m, s.goals, s.coverage, s.registration_failures
        );
        match show {
            ShowProgress::Redraw { last } => status_line.redraw(line, last),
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
    let robot = args.deploy.robot.as_str();
    #[cfg(feature = "zenoh")]
    let mut publisher = match args.publish {
        true => Some(crate::deploy_cmd::publisher(&args.deploy, &config, &setup, &trial)?),
        false => None,
    };
    let mut recorder = match &args.record {
        Some(path) => Some(
            McapRecorder::create(path, &trial, robot, &setup, &config)
                .with_context(|| format!("--record {}", path.display()))?,
        ),
        None => None,
    };
    #[cfg(feature = "foxglove")]
    let mut live = match &args.foxglove {
        Some(address) => {
            let live = FoxgloveLive::start(address, &trial, robot, config.dt_s).context("--foxglove")?;
            tell!("foxglove: serving {}", live.url());
            Some(live)
        }
        None => None,
    };
    let mut progress = progress;
    // The progress first: it holds the pace, so the views see each tick when it is due.
    let mut status = |t: &TickMessages<'_>| progress(t.status);
    let mut observers = ObserverFanOut::new([&mut status as &mut dyn TickObserver]);
    if let Some(r) = recorder.as_mut() {
        observers.push(r);
    }
    #[cfg(feature = "foxglove")]
    if let Some(l) = live.as_mut() {
        observers.push(l);
    }
    #[cfg(feature = "zenoh")]
    if let Some(p) = publisher.as_mut() {
        observers.push(p);
    }
    let result = run_trial_observed(&config, &setup, &mut observers);
    drop(observers);
    #[cfg(feature = "zenoh")]
    if let Some(published) = publisher.map(|p| p.finish()).filter(|_| !args.quiet) {
        tell!(
            "zenoh: stopped publishing ({} messages, {} queries answered)",
            published.messages,
            published.queries_answered
        );
    }
    #[cfg(feature = "foxglove")]
    if let Some(served) = live.map(FoxgloveLive::finish).filter(|_| !args.quiet) {
        tell!("foxglove: stopped serving ws://{} ({} messages sent)", served.address, served.messages);
    }
    let recording = recorder.map(|mut r| {
        r.record_result(&result.summary);
        r.finish()
    });
    report(&out, &result, recording)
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
