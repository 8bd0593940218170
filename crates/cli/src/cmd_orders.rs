//! `chrono orders`: how much knowing the order is worth, measured with the planner
//! ([`chrono_run::orders`]).
use std::path::PathBuf;

use anyhow::Result;
use chrono_env::{Split, Task};
use chrono_meta::EvalConfig;
use chrono_run::orders::OrdersStudy;

use crate::args::PlannerArgs;
use crate::usage::{arg_error, Usage};

/// Arguments of `chrono orders`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of agents (2..=8).
    #[arg(long, default_value_t = 3)]
    agents: usize,
    /// Coefficient of the order penalty (>= 0).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    beta: f64,
    /// Orders scored, comma-separated task indices; default the test split.
    #[arg(long, value_delimiter = ',')]
    tasks: Vec<usize>,
    /// Wrong orders the planner plans for, comma-separated, or `none`; default the training
    /// split. A scored order is never its own wrong order.
    #[arg(long, value_delimiter = ',')]
    wrong: Vec<String>,
    /// Evaluation episodes per order (the run's evaluation episodes: seed 20230916).
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    #[command(flatten)]
    planner: PlannerArgs,
    /// Also write the tables to this Markdown file.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Run `chrono orders`.
pub fn run(a: Args) -> Result<()> {
    let n = a.agents;
    chrono_env::task::check_agents("agents", n).map_err(|e| arg_error("agents", e))?;
    if a.episodes == 0 {
        return Err(Usage("--episodes 0: must be at least 1".into()).into());
    }
    let planner = a.planner.config()?;
    let split = Split::default_for(n);
    let tasks = if a.tasks.is_empty() { split.test.clone() } else { a.tasks.clone() };
    let wrong: Vec<usize> = match a.wrong.as_slice() {
        [] => split.train.clone(),
        [none] if none == "none" => vec![],
        list => list
            .iter()
            .map(|w| w.trim().parse::<usize>().map_err(|_| Usage(format!("--wrong {w}: must be task indices or none"))))
            .collect::<Result<_, _>>()?,
    };
    for (flag, list) in [("tasks", &tasks), ("wrong", &wrong)] {
        for &t in list {
            Task::from_index(n, t).map_err(|e| arg_error(flag, e))?;
        }
    }
    let eval = EvalConfig { episodes: a.episodes, ..EvalConfig::default() };
    eval.validate().map_err(|e| arg_error("episodes", e))?;
    chrono_env::ScenarioParams { n_agents: n, beta: a.beta, ..Default::default() }
        .validate()
        .map_err(|e| arg_error("beta", e))?;
    let md = OrdersStudy { agents: n, beta: a.beta, tasks, wrong, eval, planner }.run()?;
    print!("{md}");
    if let Some(out) = &a.out {
        chrono_run::error::write_output(out, md.as_bytes(), "--out")?;
    }
    Ok(())
}
