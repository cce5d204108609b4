//! `explore trial-key FILE`: make a trial's authentication key for nodes started by hand or on
//! other machines (`PROTOCOL.md`, "Authentication").

use anyhow::{Context, Result};
use clap::Args;
use explore::codec::TrialKey;
use std::path::PathBuf;

#[derive(Args)]
pub struct TrialKeyArgs {
    /// The key file to create (readable by its owner only); an existing file is left alone and is
    /// an error
    pub file: PathBuf,
}

pub fn trial_key(args: TrialKeyArgs) -> Result<()> {
    let key = TrialKey::generate().context("making a trial key")?;
    key.write_new_file(&args.file)?;
    say!(
        "wrote a trial key to {} (give it to the launcher and every node with --trial-key-file)",
        args.file.display()
    );
    Ok(())
}
