//! `chrono`: simulate, train and evaluate multi-agent chronological planning.
//!
//! Errors are mapped to exit codes here, once: 2 for a bad argument or config value (usage),
//! 1 for everything else (I/O, a corrupt checkpoint, a numeric fault). Every error is one line.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod atomic;
mod children;
mod cmd_eval;
mod cmd_experiment;
mod cmd_orders;
mod cmd_plot;
mod cmd_render;
mod cmd_report;
mod cmd_rollout;
mod cmd_tasks;
mod cmd_train;
mod config;
#[cfg(test)]
mod documented_commands;
mod experiment;
mod progress;
mod rundir;
mod runlock;
mod signals;
mod state;
mod training;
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
    /// Train MADDPG on one task, or pre-train (META, DR) on the training tasks, from a TOML config.
    Train(cmd_train::Args),
    /// Fine-tune a pre-trained checkpoint (or random weights) on a test task.
    Eval(cmd_eval::Args),
    /// Run the paper's protocol (pre-training, fine-tuning, tables, figures), locally or as a shard.
    Experiment(cmd_experiment::Args),
    /// Write the tables and figures of an experiment directory.
    Report(cmd_report::Args),
    /// Draw run CSVs as a figure (.svg or .png).
    Plot(cmd_plot::Args),
    /// Draw one episode as an animated SVG or a GIF (numbered landmarks, trails, collisions, order).
    Render(cmd_render::Args),
    /// How much knowing the order is worth: the planner with the true and with wrong orders, and
    /// the scripted controllers, on the evaluation episodes (Markdown tables).
    Orders(cmd_orders::Args),
}

fn main() -> ExitCode {
    signals::default_sigpipe();
    // One thread per process unless the user says otherwise: on this class of machine two
    // threads made candle slower (docs/performance.md); parallelism comes from independent runs
    // and from META's inner loops instead.
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            std::env::set_var(var, "1");
        }
    }
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Tasks(a) => cmd_tasks::run(a),
        Cmd::Rollout(a) => cmd_rollout::run(a),
        Cmd::Train(a) => cmd_train::run(a),
        Cmd::Eval(a) => cmd_eval::run(a),
        Cmd::Experiment(a) => cmd_experiment::run(a),
        Cmd::Report(a) => cmd_report::run(a),
        Cmd::Plot(a) => cmd_plot::run(a),
        Cmd::Render(a) => cmd_render::run(a),
        Cmd::Orders(a) => cmd_orders::run(a),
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
