//! Flags several commands share: the world (`--agents`, `--beta`, `--context`,
//! `--goal-direction`), the planner's budget (`--planner-*`) and `--policy`, each parsed into
//! its typed value.
use anyhow::Result;
use chrono_env::{Env, OrderContext, PlannerConfig, ScenarioParams, Task, WorldSpec};
use chrono_run::policies::{PlannerChoice, PolicyName};

use crate::usage::{arg_error, RangeError, Usage};

/// The world on the command line: team size, beta and observation (as a policy was trained).
#[derive(clap::Args, Debug, Clone)]
pub struct WorldArgs {
    /// Coefficient of the order penalty (>= 0).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub beta: f64,
    /// Number of agents (2..=8).
    #[arg(long, default_value_t = 3)]
    pub agents: usize,
    /// What the observation says about the order: none (the paper's), inferred or oracle
    /// (a checkpoint must be played with the context it was trained with).
    #[arg(long, default_value = "none", value_parser = parse_context)]
    pub context: OrderContext,
    /// Append the direction to each agent's own landmark to its observation (as trained).
    #[arg(long)]
    pub goal_direction: bool,
}

/// `--context NAME`, typed.
fn parse_context(s: &str) -> Result<OrderContext, String> {
    OrderContext::parse(s).map_err(|e| e.parts().map_or(e.to_string(), |(_, _, allowed)| allowed.to_string()))
}

impl WorldArgs {
    /// The world with these flags on `task`, naming the flag at fault.
    pub fn env(&self, task: usize) -> Result<Env> {
        let scenario = ScenarioParams {
            n_agents: self.agents,
            beta: self.beta,
            context: self.context,
            goal_direction: self.goal_direction,
            ..Default::default()
        };
        let (cfg, task) = WorldSpec { scenario, task }.resolve().map_err(|e| {
            let name = e.parts().map_or(String::new(), |(key, _, _)| key.to_string());
            arg_error(&name, e)
        })?;
        cfg.init(task).map_err(|e| Usage(e.to_string()).into())
    }
}

/// The planner's budget and order on the command line (`--policy planner`); unset values are
/// [`PlannerConfig::default`]'s.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct PlannerArgs {
    /// --policy planner: candidate action sequences per CEM round (1..=65536).
    #[arg(long, value_name = "N")]
    planner_samples: Option<usize>,
    /// --policy planner: steps planned ahead, cut at the episode's end (1..=1000).
    #[arg(long, value_name = "STEPS")]
    planner_horizon: Option<usize>,
    /// --policy planner: CEM rounds per step (1..=100).
    #[arg(long, value_name = "N")]
    planner_iterations: Option<usize>,
    /// --policy planner: best candidates the sampling is refit to (1..=samples; default the
    /// default's, at most --planner-samples).
    #[arg(long, value_name = "N")]
    planner_elites: Option<usize>,
    /// --policy planner: spread of the sampling at the start of each step, in (0, 2].
    #[arg(long, value_name = "STD")]
    planner_init_std: Option<f64>,
}

impl PlannerArgs {
    /// The budget these flags give, validated; an error names the flag.
    pub fn config(&self) -> Result<PlannerConfig> {
        let d = PlannerConfig::default();
        let samples = self.planner_samples.unwrap_or(d.samples);
        let c = PlannerConfig {
            samples,
            horizon: self.planner_horizon.unwrap_or(d.horizon),
            iterations: self.planner_iterations.unwrap_or(d.iterations),
            elites: self.planner_elites.unwrap_or(d.elites.min(samples)),
            init_std: self.planner_init_std.unwrap_or(d.init_std),
        };
        c.validate().map_err(|e| {
            let key = e.parts().map_or(String::new(), |(key, _, _)| key.replace('_', "-"));
            arg_error(&format!("planner-{key}"), e)
        })?;
        Ok(c)
    }

    /// The budget, and the order `planner_task` (`--planner-task`) in worlds of `agents` agents.
    pub fn choice(&self, agents: usize, planner_task: Option<usize>) -> Result<PlannerChoice> {
        let order = match planner_task {
            Some(t) => Some(Task::from_index(agents, t).map_err(|e| arg_error("planner-task", e))?),
            None => None,
        };
        Ok(PlannerChoice { config: self.config()?, order })
    }
}

/// `--policy NAME`, typed (a path is checked when the policy is built).
pub fn parse_policy(s: &str) -> Result<PolicyName, std::convert::Infallible> {
    s.parse()
}
