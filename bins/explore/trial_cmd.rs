//! `explore trial`: one trial of an experiment, self-contained: what the supervisor's workers run
//! as child processes, and what a batch scheduler's array job (Slurm, Kubernetes indexed jobs)
//! can run without the supervisor; `explore report` merges the results.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::experiment::{Experiment, RunDir, TRIAL_RECORDING_FILE, TrialDeploy, finish_attempt};
use explore::launch::InProcessRun;
use explore::runtime::TrialSetup;
use std::path::PathBuf;

use crate::deploy_cmd::{DeployArgs, DeployMode, run_processes};
use crate::load_world;

/// Environment variables a batch scheduler sets to the index of an array job's task.
const ARRAY_INDEX_VARS: [&str; 2] = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"];

/// Test hook: `EXPLORE_TRIAL_FAULT="abort:3,hang:5,fail:7,slow:2"` makes trial 3 abort and trial
/// 5 hang on their first attempt, trial 7 fail on every attempt, and trial 2's first attempt wait
/// 6 s before it runs. Tests of the supervisor use it to
/// crash workers deterministically; it does nothing unless set.
const FAULT_VAR: &str = "EXPLORE_TRIAL_FAULT";

/// How the supervisor's child trials run for `--deploy mode` (it forwards the mode to them).
impl From<DeployMode> for TrialDeploy {
    fn from(mode: DeployMode) -> Self {
        match mode {
            DeployMode::InProcess => TrialDeploy::InProcess,
            DeployMode::Processes => TrialDeploy::Processes,
        }
    }
}

#[derive(Args)]
pub struct TrialArgs {
    /// Experiment file (TOML, see config/experiments/)
    #[arg(long)]
    pub experiment: PathBuf,
    /// Index of the trial in the experiment's list (0-based; `explore experiment FILE --list`
    /// prints it) [default: $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX]
    #[arg(long)]
    pub index: Option<usize>,
    /// Output directory: the trial's summary.json, trajectory.csv, map.png, ..., trial.toml and
    /// result.json [default: runs/<experiment>/trials/<index>]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Which attempt this is (recorded in result.json; the supervisor sets it)
    #[arg(long, default_value_t = 1)]
    pub attempt: u32,
    /// Refuse to run unless the experiment file's SHA-256 is this (the supervisor sets it, so a
    /// file edited during a run is noticed)
    #[arg(long)]
    pub expect_sha256: Option<String>,
    /// Where the nodes run, as for `explore run` (--deploy processes: the four node processes over
    /// Zenoh; the trial id defaults to <experiment>-<index>)
    #[command(flatten)]
    pub deploy: DeployArgs,
    /// No output but errors
    #[arg(long)]
    pub quiet: bool,
    /// Put the in-process trial on Zenoh while it runs, as `explore run --publish` does (at
    /// --connect, or a router of its own at --listen); the supervisor sets it for `publish = true`
    #[cfg(feature = "zenoh")]
    #[arg(long)]
    pub publish: bool,
}

fn array_index() -> Result<usize> {
    for var in ARRAY_INDEX_VARS {
        if let Ok(v) = std::env::var(var) {
            return v.trim().parse().with_context(|| format!("${var}={v:?} is not a trial index"));
        }
    }
    bail!(
        "--index is required (or run as an array job task: ${} or ${})",
        ARRAY_INDEX_VARS[0],
        ARRAY_INDEX_VARS[1]
    )
}

fn inject_fault(index: usize, attempt: u32) {
    let Ok(spec) = std::env::var(FAULT_VAR) else { return };
    for item in spec.split(',') {
        let Some((kind, i)) = item.trim().split_once(':') else { continue };
        if i.parse::<usize>().ok() != Some(index) {
            continue;
        }
        match kind {
            "abort" if attempt == 1 => std::process::abort(),
            "hang" if attempt == 1 => std::thread::sleep(std::time::Duration::from_secs(3600)),
            "slow" if attempt == 1 => std::thread::sleep(std::time::Duration::from_secs(6)),
            "fail" => {
                tell!("error: injected failure ({FAULT_VAR})");
                std::process::exit(3);
            }
            _ => {}
        }
    }
}

pub fn trial(args: TrialArgs) -> Result<()> {
    let path = &args.experiment;
    let experiment = Experiment::load(path)?;
    if let Some(expected) = &args.expect_sha256
        && *expected != experiment.sha256
    {
        bail!(
            "{}: the file changed (sha256 {}, the supervisor started with {expected})",
            path.display(),
            experiment.sha256
        );
    }
    let index = match args.index {
        Some(i) => i,
        None => array_index()?,
    };
    let trial = experiment.trial(index)?;
    experiment.check_deploy(args.deploy.deploy.into()).with_context(|| path.display().to_string())?;
    let out = args.out.clone().unwrap_or_else(|| RunDir::default_for(&experiment.name).trial(index));
    inject_fault(index, args.attempt);
    let config = &trial.config;
    let (world, start) = load_world(&config.world, config.start)?;
    let setup = TrialSetup::new(world, start, config).with_context(|| format!("trial {}", trial.key))?;
    let trial_id = explore::key_segment::key_segment_from(&format!("{}-{index}", experiment.name));
    let (result, recording) = match args.deploy.deploy {
        DeployMode::InProcess => {
            let mut run = InProcessRun::new(config, &setup, &trial_id, &args.deploy.robot);
            #[cfg(feature = "zenoh")]
            if args.publish {
                crate::deploy_cmd::publish(&mut run, &args.deploy, &trial_id)?;
            }
            if experiment.record {
                std::fs::create_dir_all(&out).with_context(|| out.display().to_string())?;
                run.record(&out.join(TRIAL_RECORDING_FILE))
                    .with_context(|| format!("recording trial {}", trial.key))?;
            }
            let outcome = run.run(|_| {});
            (outcome.result, outcome.recording)
        }
        DeployMode::Processes => {
            let mut deploy = args.deploy.clone();
            if deploy.trial.is_none() {
                deploy.trial = Some(trial_id);
            }
            std::fs::create_dir_all(&out).with_context(|| out.display().to_string())?;
            (run_processes(&deploy, config, &setup, &out, |_| {})?, None)
        }
    };
    finish_attempt(&experiment, trial, &out, &result, recording, args.attempt)?;
    if !args.quiet {
        let s = &result.summary;
        say!(
            "trial {index} {}: {} after {:.2} m, coverage {:.3}, {:.2} s; trajectory sha256 {}",
            trial.key,
            s.termination.as_str(),
            s.path_length_m,
            s.coverage,
            s.wall_time_s,
            s.trajectory_sha256
        );
    }
    Ok(())
}
