//! `chrono report DIR`: the tables and figures of an experiment directory, from its run CSVs
//! (merging what the shards of a distributed experiment wrote into the same folder).
use std::path::PathBuf;

use anyhow::Result;

/// Arguments of `chrono report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The experiment directory (holds experiment.toml, pretrain/ and finetune/).
    dir: PathBuf,
    /// Report the runs that are finished even if the plan is not (by default an unfinished
    /// plan is an error listing what is missing).
    #[arg(long)]
    partial: bool,
}

/// Run `chrono report`.
pub fn run(a: Args) -> Result<()> {
    let written = chrono_run::report::report(&a.dir, a.partial)?;
    println!("wrote {}", written.join(", "));
    Ok(())
}
