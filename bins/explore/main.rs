//! `explore`: run frontier-exploration trials and benchmark the kernels.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use explore::geometry::Pose2;
use explore::world::{FreeRule, START_AUTO, StartPose, World, resolve_world};
use std::process::ExitCode;
use std::sync::Arc;

/// `println!` that carries on when stdout is closed (`explore run … | head`): the trial still
/// runs to its end and writes every file, where `println!` would panic half-way.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `eprintln!` that carries on when stderr is closed, as [`say!`].
macro_rules! tell {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod bench_cmd;
mod deploy_cmd;
mod experiment_cmd;
mod explain_cmd;
#[cfg(all(feature = "zenoh", feature = "foxglove"))]
mod monitor_cmd;
mod progress_ui;
mod replay_cmd;
mod report_cmd;
mod run_cmd;
mod segment_cmd;
mod trial_cmd;
mod trial_key_cmd;
#[cfg(feature = "zenoh")]
mod watch_cmd;
#[cfg(feature = "zenoh")]
mod worker_cmd;
mod worldgen_cmd;

#[derive(Parser)]
#[command(
    name = "explore",
    version,
    about = "Frontier-based exploration after Holz et al. (ISR/ROBOTIK 2010)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Explore a world with one strategy until no reachable frontier is left; write summary.json,
    /// trajectory.csv, goals.csv and map.png.
    Run(run_cmd::RunArgs),
    /// Time the kernels (distance transform, reachability, frontiers, ray casting, scan
    /// integration) on a world's own grid at its native resolution.
    Bench(bench_cmd::BenchArgs),
    /// Segment a map into rooms at the critical points of its Voronoi diagram (Holz et al. 2010,
    /// sec. 2.4); write segments.png, voronoi.png and segments.json.
    Segment(segment_cmd::SegmentArgs),
    /// Segment a map and score it against a ground-truth image (ipa room-segmentation benchmark).
    SegmentEval(segment_cmd::SegmentEvalArgs),
    /// Show live what a deployed trial (`run --deploy processes`) is doing: tick, pose, goal, path
    /// length and coverage so far; exit when the trial ends.
    #[cfg(feature = "zenoh")]
    Watch(watch_cmd::WatchArgs),
    /// Bridge every trial on a Zenoh network (deployed, `run --publish`, an experiment's with
    /// `publish = true`) to one Foxglove WebSocket server, each under /explore/<trial>/<robot>/;
    /// trials appear and disappear as they start and end.
    #[cfg(all(feature = "zenoh", feature = "foxglove"))]
    Monitor(monitor_cmd::MonitorArgs),
    /// Run every trial of an experiment file (worlds x strategies x seeds) on parallel workers;
    /// append each result to DIR/results.jsonl; --resume continues an interrupted run.
    Experiment(experiment_cmd::ExperimentArgs),
    /// Run one trial of an experiment file, self-contained (what the supervisor's workers and
    /// batch-scheduler array jobs run); write its outputs and result.json.
    Trial(trial_cmd::TrialArgs),
    /// Write DIR/report.md and DIR/figures/ from an experiment's results (the paper's Tables 1-3
    /// and Fig. 8 beside ours), merging trials/*/result.json into results.jsonl first.
    Report(report_cmd::ReportArgs),
    /// Re-run a recording's SLAM and explorer from its recorded scans, odometry and true poses,
    /// and compare what they compute with what it recorded; --check fails on any difference.
    Replay(replay_cmd::ReplayArgs),
    /// Print a recorded trial's goal decisions: why a goal was needed, what the strategy chose
    /// and what it weighed (path costs; for dt gain and utility; for closest-rr-seg the segment).
    Explain(explain_cmd::ExplainArgs),
    /// Pull trials from a supervisor (`explore experiment FILE --listen ENDPOINT`) over Zenoh, run
    /// them and send back their results, until the experiment is done.
    #[cfg(feature = "zenoh")]
    Worker(worker_cmd::WorkerArgs),
    /// Generate a procedural floor plan (office, corridor, loop, aliasing, clutter, hall) and write
    /// it as DIR/gen-KIND-SEED.yaml + .pgm (map_server format); `--world gen:KIND:SEED` uses the
    /// same map without writing it.
    Worldgen(worldgen_cmd::WorldgenArgs),
    /// Make a trial's authentication key (64 hex digits, mode 0600) for a launcher and nodes
    /// started apart: `run --deploy processes --external-nodes --trial-key-file FILE`, and
    /// `explore-<node> --trial-key-file FILE`.
    TrialKey(trial_key_cmd::TrialKeyArgs),
}

/// `--start`: `auto` or `x_m,y_m,theta_deg`.
pub(crate) fn parse_start(s: &str) -> Result<StartPose> {
    if s.trim() == START_AUTO {
        return Ok(StartPose::Auto);
    }
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--start: expected \"auto\" or \"x_m,y_m,theta_deg\", got \"{s}\"");
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--start: \"{p}\" is not a finite number"))?;
    }
    Ok(StartPose::At(Pose2::new(v[0], v[1], v[2].to_radians())))
}

/// A `--*-s` flag's seconds as a duration: an error naming the flag for a value no duration holds
/// (negative, NaN, infinite or beyond about 584 billion years), never a panic.
#[cfg(feature = "zenoh")]
pub(crate) fn seconds_flag(flag: &str, seconds: f64) -> Result<std::time::Duration> {
    std::time::Duration::try_from_secs_f64(seconds).map_err(|_| {
        anyhow::anyhow!("{flag} must be a finite, non-negative number of seconds, got {seconds}")
    })
}

/// The world and its start pose: `start` if given (`auto`: the widest free cell), else the
/// world's own, else the widest free cell.
pub(crate) fn load_world(arg: &str, start: Option<StartPose>) -> Result<(Arc<World>, Pose2)> {
    let spec = resolve_world(arg, FreeRule::MapServer).with_context(|| format!("--world {arg}"))?;
    let start = spec.start_pose(start).with_context(|| format!("--world {arg}: the map has no free cell"))?;
    Ok((Arc::new(spec.world), start))
}

fn main() -> ExitCode {
    // The heap policy of every trial process (README, "Memory"); false only off glibc.
    explore::runtime::return_large_blocks_to_os();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run_cmd::run(a),
        Command::Bench(a) => bench_cmd::bench(a),
        Command::Segment(a) => segment_cmd::segment_map(a),
        Command::SegmentEval(a) => segment_cmd::segment_eval(a),
        #[cfg(feature = "zenoh")]
        Command::Watch(a) => watch_cmd::watch(a),
        #[cfg(all(feature = "zenoh", feature = "foxglove"))]
        Command::Monitor(a) => monitor_cmd::monitor(a),
        Command::Experiment(a) => experiment_cmd::experiment(a),
        Command::Trial(a) => trial_cmd::trial(a),
        Command::Report(a) => report_cmd::report(a),
        Command::Replay(a) => replay_cmd::replay(a),
        Command::Explain(a) => explain_cmd::explain(a),
        #[cfg(feature = "zenoh")]
        Command::Worker(a) => worker_cmd::worker(a),
        Command::Worldgen(a) => worldgen_cmd::worldgen(a),
        Command::TrialKey(a) => trial_key_cmd::trial_key(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tell!("error: {}", explore::error_text::causes_once(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}
