//! `chrono tasks`: the catalogue of orders and the default split.
use anyhow::Result;
use chrono_env::{task_count, Split, Task};

use crate::usage::arg_error;

/// Arguments of `chrono tasks`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of agents (2..=8).
    #[arg(long, default_value_t = 3)]
    agents: usize,
}

/// Print one line per task: index, order, train/test.
pub fn run(a: Args) -> Result<()> {
    chrono_env::task::check_agents("agents", a.agents).map_err(|e| arg_error("agents", e))?;
    let split = Split::default_for(a.agents);
    println!("# {} agents, {} tasks; order[k] is the agent that must be k-th", a.agents, task_count(a.agents));
    println!("task\torder\tsplit");
    for t in 0..task_count(a.agents) {
        let order = Task::from_index(a.agents, t).map_err(|e| arg_error("task", e))?.order();
        let order: Vec<String> = order.iter().map(|o| o.to_string()).collect();
        let role = if split.test.contains(&t) { "test" } else { "train" };
        println!("{t}\t({})\t{role}", order.join(","));
    }
    Ok(())
}
