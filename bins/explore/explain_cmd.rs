//! `explore explain`: a recorded trial's goal decisions as a table.

use anyhow::{Context, Result};
use clap::Args;
use explore::recording::{decision_table, find_recording, read_decisions};
use std::path::PathBuf;

#[derive(Args)]
pub struct ExplainArgs {
    /// A recording (`explore run --record FILE.mcap`), or a directory holding one (an
    /// experiment's trials/<index>/ with its trial.mcap)
    pub path: PathBuf,
    /// Print each decision as one JSON line (with every candidate and its score terms) instead
    /// of the table
    #[arg(long)]
    pub json: bool,
}

pub fn explain(args: ExplainArgs) -> Result<()> {
    let file = find_recording(&args.path).context("explain")?;
    let log = read_decisions(&file).context("explain")?;
    if args.json {
        for d in &log.decisions {
            say!("{}", serde_json::to_string(d).context("a decision as JSON")?);
        }
        return Ok(());
    }
    say!(
        "{}: trial {}/{}, strategy {}, {} decisions",
        file.display(),
        log.trial,
        log.robot,
        log.strategy,
        log.decisions.len()
    );
    let table = decision_table(&log.decisions, log.dt_s);
    say!("{}", table.trim_end());
    Ok(())
}
