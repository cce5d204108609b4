//! `explore`: run frontier-exploration trials and benchmark the kernels.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use explore::bench::run_kernels;
use explore::config::{TrialConfig, TrialFile};
use explore::evaluation::widest_free_pose;
use explore::geometry::Pose2;
use explore::message::{TrialState, TrialStatus};
use explore::output::write_trial_outputs;
use explore::runtime::{TrialSetup, run_trial};
use explore::world::{FreeRule, World, resolve_world};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

mod segment_cmd;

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
    Run(RunArgs),
    /// Time the kernels (distance transform, reachability, frontiers, ray casting, scan
    /// integration) on a world's own grid at its native resolution.
    Bench(BenchArgs),
    /// Segment a map into rooms at the critical points of its Voronoi diagram (Holz et al. 2010,
    /// sec. 2.4); write segments.png, voronoi.png and segments.json.
    Segment(segment_cmd::SegmentArgs),
    /// Segment a map and score it against a ground-truth image (ipa room-segmentation benchmark).
    SegmentEval(segment_cmd::SegmentEvalArgs),
}

#[derive(Args)]
struct RunArgs {
    /// World: a built-in name (cave, hospital, avz), a map_server .yaml, or a world.toml
    /// [default: cave, or the config file's trial.world]
    #[arg(long)]
    world: Option<String>,
    /// Start pose "x_m,y_m,theta_deg" in the world frame [default: the world's start pose; for a
    /// bare .yaml, the free cell with the largest clearance]
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Exploration strategy: random, closest, closest-rr (repetitive re-checking), closest-rr-seg
    /// (re-checking plus map segmentation), dt (decision-theoretic) [default: closest]
    #[arg(long)]
    strategy: Option<String>,
    /// dt: candidate poses per decision [default: 500]
    #[arg(long)]
    samples: Option<usize>,
    /// dt: λ of u(p) = I(p)·exp(−λ·L(p)), per metre of path [default: 0.2]
    #[arg(long, allow_hyphen_values = true)]
    lambda: Option<f64>,
    /// Seed of the trial's random streams (sensor noise, odometry noise, strategy) [default: 1]
    #[arg(long)]
    seed: Option<u64>,
    /// Cap on simulated time in seconds; a trial that hits it ends with termination "time_cap"
    /// [default: 3600]
    #[arg(long, allow_hyphen_values = true)]
    sim_time_cap_s: Option<f64>,
    /// Trial configuration file (TOML; see config/trial.toml for every key and its default).
    /// Flags override the file
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output directory [default: runs/<world>-<strategy>-seed<seed>]
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress output
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// World whose grid the kernels run on [default: cave]
    #[arg(long, default_value = "cave")]
    world: String,
    /// Print one JSON object instead of a table
    #[arg(long)]
    json: bool,
    /// Runs per kernel; the median is reported
    #[arg(long, default_value_t = 15)]
    repeats: usize,
}

fn parse_start(s: &str) -> Result<Pose2> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--start: expected \"x_m,y_m,theta_deg\", got \"{s}\"");
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--start: \"{p}\" is not a finite number"))?;
    }
    Ok(Pose2::new(v[0], v[1], v[2].to_radians()))
}

/// The world and its start pose: `start` if given, else the world's own, else the widest free cell.
fn load_world(arg: &str, start: Option<Pose2>) -> Result<(Arc<World>, Pose2)> {
    let spec = resolve_world(arg, FreeRule::MapServer).with_context(|| format!("--world {arg}"))?;
    let world = spec.world;
    let start = match start.or(spec.start) {
        Some(s) => s,
        None => {
            widest_free_pose(&world).with_context(|| format!("--world {arg}: the map has no free cell"))?
        }
    };
    Ok((Arc::new(world), start))
}

fn run(args: RunArgs) -> Result<()> {
    let mut file = match &args.config {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("--config {}", path.display()))?;
            TrialFile::from_toml(&text).with_context(|| format!("--config {}", path.display()))?
        }
        None => TrialFile::default(),
    };
    let t = &mut file.trial;
    if args.world.is_some() {
        t.world = args.world.clone();
    }
    if let Some(s) = &args.strategy {
        t.strategy = Some(s.clone());
    }
    if args.seed.is_some() {
        t.seed = args.seed;
    }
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
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = std::path::Path::new(&config.world)
            .file_stem()
            .map_or("world".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("runs").join(format!("{stem}-{}-seed{}", config.strategy, config.seed))
    });

    let interactive = std::io::stderr().is_terminal();
    if !args.quiet {
        eprintln!(
            "exploring {} with {} (seed {}) from ({:.2}, {:.2}, {:.0}°); {} reachable free cells to cover",
            config.world,
            config.strategy,
            config.seed,
            start.x_m,
            start.y_m,
            start.theta_rad.to_degrees(),
            setup.coverage_reference.cell_count()
        );
    }
    let mut last_print = Instant::now();
    let mut last_sim_print = 0.0;
    let progress = |s: &TrialStatus| {
        if args.quiet {
            return;
        }
        let done = s.state != TrialState::Running;
        let line = format!(
            "tick {:>6}  sim {:>7.1} s  path {:>7.2} m  goals {:>4}",
            s.tick, s.sim_time_s, s.path_length_m, s.goals
        );
        if interactive {
            if done || last_print.elapsed().as_millis() >= 100 {
                eprint!("\r{line}");
                let _ = std::io::stderr().flush();
                last_print = Instant::now();
            }
            if done {
                eprintln!();
            }
        } else if done || s.sim_time_s - last_sim_print >= 60.0 {
            eprintln!("{line}");
            last_sim_print = s.sim_time_s;
        }
    };
    let result = run_trial(&config, &setup, progress);
    let files = write_trial_outputs(&out, &result).context("writing results")?;
    let s = &result.summary;
    println!("world            {}", s.world);
    println!("strategy         {}", s.strategy);
    println!("seed             {}", s.seed);
    println!("termination      {}", s.termination.as_str());
    println!("path length      {:.2} m", s.path_length_m);
    println!("coverage         {:.4}", s.coverage);
    println!("goals            {}", s.goals);
    println!("sim time         {:.1} s", s.sim_time_s);
    println!(
        "wall time        {:.3} s ({:.0}x real time)",
        s.wall_time_s,
        s.sim_time_s / s.wall_time_s.max(1e-9)
    );
    println!("trajectory sha   {}", s.trajectory_sha256);
    for f in files {
        println!("wrote            {}", f.display());
    }
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    if args.repeats == 0 {
        bail!("--repeats must be at least 1");
    }
    let (world, start) = load_world(&args.world, None)?;
    let r = run_kernels(&world, start, args.repeats)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "world {} ({} x {} cells at {} m, {} cells)",
            r.world, r.width, r.height, r.resolution_m, r.cells
        );
        println!("distance transform       {:>10.2} ns/cell", r.edt_ns_per_cell);
        println!(
            "reachability (Dijkstra)  {:>10.2} ns/cell ({:.2} ns per reached cell, {} reached)",
            r.reachability_ns_per_cell, r.reachability_ns_per_reached_cell, r.reachable_cells
        );
        println!(
            "frontier extraction      {:>10.2} ns/cell ({} frontier cells)",
            r.frontiers_ns_per_cell, r.frontier_cells
        );
        println!("re-check (goal still a frontier?) {:>6.2} ns per check", r.recheck_ns_per_check);
        println!("ray casting (grid)       {:>10.3} M rays/s", r.raycast_rays_per_s / 1e6);
        println!("ray casting (parry2d)    {:>10.3} M rays/s", r.raycast_parry_rays_per_s / 1e6);
        println!("scan integration         {:>10.2} us per 181-beam scan", r.scan_integration_us);
    }
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run(a),
        Command::Bench(a) => bench(a),
        Command::Segment(a) => segment_cmd::segment_map(a),
        Command::SegmentEval(a) => segment_cmd::segment_eval(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
