//! `chrono`: simulate, train and evaluate multi-agent chronological planning.
//!
//! Errors are mapped to exit codes here, once: 2 for a bad argument or config value (usage),
//! 1 for everything else (I/O, a corrupt checkpoint, a numeric fault). Every error is one line.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod atomic;
mod cmd_rollout;
mod cmd_tasks;
mod usage;

pub use usage::Usage;

/// Multi-agent chronological planning: the particle world of Hu et al. (2023), MADDPG and
/// Reptile-MADDPG.
#[derive(Parser, Debug)]
#[command(name = "chrono", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Print the task catalogue (orders of the agents) and the train/test split.
    Tasks(cmd_tasks::Args),
    /// Play episodes with a fixed or trained policy and write a per-step trace CSV.
    Rollout(cmd_rollout::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Tasks(a) => cmd_tasks::run(a),
        Cmd::Rollout(a) => cmd_rollout::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = if e.is::<Usage>() { 2 } else { 1 };
            eprintln!("error: {e:#}");
            ExitCode::from(code)
        }
    }
}
