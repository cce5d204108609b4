//! `explore replay`: re-run a recording's SLAM and explorer and compare with what it recorded.

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::recording::{ReplayReport, replay as replay_recording};
use std::path::PathBuf;

#[derive(Args)]
pub struct ReplayArgs {
    /// A recording of `explore run --record FILE.mcap` (or an experiment's trials/<i>/trial.mcap)
    pub file: PathBuf,
    /// Exit non-zero, naming the first tick and message, unless every recomputed message, the
    /// run digest and the trajectory sha equal the recorded ones
    #[arg(long)]
    pub check: bool,
    /// Print the report as one JSON object instead of lines
    #[arg(long)]
    pub json: bool,
}

fn compared(recorded: Option<&String>, replayed: &str) -> &'static str {
    match recorded {
        None => "(the recording has none: its trial did not finish)",
        Some(r) if r == replayed => "(the recording's: identical)",
        Some(_) => "(DIFFERS from the recording's)",
    }
}

pub fn replay(args: ReplayArgs) -> Result<()> {
    let file = args.file.display().to_string();
    let r: ReplayReport = replay_recording(&args.file).context("replay")?;
    if args.json {
        say!("{}", serde_json::to_string(&r).context("the report as JSON")?);
    } else {
        say!(
            "replayed         {}/{}: {} ticks, {:.1} s of sim time in {:.2} s ({:.0}x real time)",
            r.trial,
            r.robot,
            r.ticks,
            r.sim_time_s,
            r.wall_time_s,
            r.real_time_factor()
        );
        say!("run_digest       {} {}", r.run_digest, compared(r.recorded_run_digest.as_ref(), &r.run_digest));
        say!(
            "trajectory       {} {}",
            r.trajectory_sha256,
            compared(r.recorded_trajectory_sha256.as_ref(), &r.trajectory_sha256)
        );
        match &r.first_mismatch {
            None => say!("messages         every pose, map update and explorer tick as recorded"),
            Some(m) => say!(
                "messages         {} ticks differ; the first: tick {}, {}",
                r.mismatched_ticks,
                m.tick,
                m.channel
            ),
        }
    }
    if args.check && !r.is_identical() {
        match &r.first_mismatch {
            Some(m) => bail!(
                "{file}: tick {}: the recomputed {} message differs from the recorded one ({} ticks differ in all)",
                m.tick,
                m.channel,
                r.mismatched_ticks
            ),
            None => bail!("{file}: every message as recorded, but the run digest or trajectory sha differs"),
        }
    }
    Ok(())
}
