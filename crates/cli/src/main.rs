//! `chrono`: simulate, train and evaluate multi-agent chronological planning.
//!
//! Errors are mapped to exit codes here, once: 2 for anything the user can fix by changing the
//! input (an argument, a config value, a file they named: a corrupt or wrong checkpoint, an
//! output path that must not be replaced, a run directory another process holds, a resumed run
//! whose config.toml was edited), 1 for I/O and internal faults (a full disk, a failed read, a
//! numeric fault in training, an unfinished experiment or a finished run without its curve in
//! `chrono report`), 130 / 143 for a run stopped by SIGINT / SIGTERM with its state saved.
//! Every error is one line.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod cmd_eval;
mod cmd_experiment;
mod cmd_orders;
mod cmd_plot;
mod cmd_render;
mod cmd_report;
mod cmd_rollout;
mod cmd_tasks;
mod cmd_train;
#[cfg(test)]
mod documented_commands;
mod summary;
mod usage;

use chrono_run::signals;
pub use chrono_run::Usage;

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
    // clap takes paths as OS strings, but a run records its command line as text: an argument
    // that is not UTF-8 is refused here, before anything is made.
    if let Some((k, arg)) = std::env::args_os().enumerate().skip(1).find(|(_, a)| a.to_str().is_none()) {
        eprintln!(
            "error: argument {k} ({}) is not valid UTF-8; chrono takes UTF-8 paths and values",
            arg.to_string_lossy()
        );
        return ExitCode::from(2);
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
            if let Some(sig) = stopped_by(&e) {
                eprintln!("{}", one_line(&e));
                return ExitCode::from(signals::exit_code(sig) as u8);
            }
            let code = if is_usage(&e) { 2 } else { 1 };
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(code)
        }
    }
}

/// Whether the user can fix `e` by changing the input (exit code 2): a usage error, or a path
/// they gave that cannot name a file (a file where a folder must be, a name too long).
fn is_usage(e: &anyhow::Error) -> bool {
    e.is::<Usage>()
        || e.is::<chrono_run::ConfigError>()
        || e.downcast_ref::<chrono_run::Error>().is_some_and(chrono_run::Error::is_usage)
        || e.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(is_path_error))
}

/// An OS error that says the path itself is wrong, not the machine.
fn is_path_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind;
    matches!(e.kind(), ErrorKind::NotADirectory | ErrorKind::InvalidFilename)
}

/// The signal that stopped a command before it had anything to save (a wait for a FIFO's
/// reader), if that is how `e` ended.
fn stopped_by(e: &anyhow::Error) -> Option<i32> {
    e.chain().find_map(|c| match c.downcast_ref::<chrono_run::Error>() {
        Some(chrono_run::Error::Stopped { signal, .. }) => Some(*signal),
        _ => match c.downcast_ref::<chrono_files::Error>() {
            Some(chrono_files::Error::Stopped { signal, .. }) => Some(*signal),
            _ => None,
        },
    })
}

/// Print how to continue a stopped run and exit with the signal's code (130, 143).
pub fn exit_stopped(
    signal: i32,
    command: &str,
    dir: &std::path::Path,
    done: u64,
    unit: chrono_run::driver::Unit,
    saved: Option<&std::path::Path>,
) -> ! {
    eprintln!("{}", chrono_run::driver::stopped_message(signal, command, dir, done, unit, saved));
    std::process::exit(signals::exit_code(signal))
}

/// Say that a run stopped before its first state has nothing to resume and exit with the
/// signal's code (130, 143).
pub fn exit_not_started(signal: i32, dir: &std::path::Path, removed: bool) -> ! {
    eprintln!("{}", chrono_run::driver::not_started_message(signal, dir, removed));
    std::process::exit(signals::exit_code(signal))
}

/// The error and its causes on one line, each cause once: a library error that shows its
/// source in its own message (`candle: ...`, an OS error) is not followed by that source again.
fn one_line(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg.replace('\n', " ")
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let os = std::io::Error::from_raw_os_error(28);
        let e =
            anyhow::Error::new(std::io::Error::new(os.kind(), os.to_string())).context(format!("x.csv: write: {os}"));
        assert_eq!(super::one_line(&e), format!("x.csv: write: {os}"));
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(super::one_line(&e), "outer: inner");
    }
}
