//! `explore report`: tables, statistics and figures of an experiment's results.

use anyhow::{Context, Result};
use clap::Args;
use explore::experiment::write_report;
use std::path::PathBuf;

#[derive(Args)]
pub struct ReportArgs {
    /// The experiment's output directory (holding results.jsonl and/or trials/*/result.json)
    pub dir: PathBuf,
}

pub fn report(args: ReportArgs) -> Result<()> {
    let out = write_report(&args.dir).with_context(|| format!("report of {}", args.dir.display()))?;
    if let Some(torn) = &out.open.torn_tail {
        tell!(
            "warning: results.jsonl ended in a torn line (line {}, {} bytes); cut it off (kept in {})",
            torn.line,
            torn.bytes,
            torn.saved_to.display()
        );
    }
    if out.merged > 0 {
        say!("merged           {} results from {}/trials/*/result.json", out.merged, args.dir.display());
    }
    say!("wrote            {}", out.report.display());
    for f in &out.figures {
        say!("wrote            {}", f.display());
    }
    Ok(())
}
