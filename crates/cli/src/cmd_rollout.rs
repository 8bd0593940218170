//! `chrono rollout`: play episodes and write a per-step trace.
use std::path::PathBuf;

use anyhow::Result;
pub use chrono_env::rollout::rollout_rngs;
use chrono_env::{Env, EnvConfig, OrderContext, PlannerConfig, Rollout, ScenarioParams, Task};
use chrono_run::error::output_error;
use chrono_run::policies::{PlannerChoice, PolicyName};
use chrono_run::signals;
use chrono_run::trace::Trace;

use crate::usage::{arg_error, RangeError, Usage};

/// Arguments of `chrono rollout`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task index in the catalogue (`chrono tasks` lists them).
    #[arg(long)]
    task: usize,
    /// Seed of the episode resets and of the policy's random draws.
    #[arg(long)]
    seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// random, zero, scripted, scripted-inferred (needs --context inferred), planner (the
    /// order-aware planner, an oracle of the dynamics; budget in --planner-*), or the path of a
    /// trained checkpoint.
    #[arg(long, default_value = "random", value_parser = parse_policy)]
    policy: PolicyName,
    #[command(flatten)]
    planner: PlannerArgs,
    /// --policy planner: the order (task index) it plans for; default --task. Another order is
    /// the planner planning for the wrong order.
    #[arg(long, value_name = "TASK")]
    planner_task: Option<usize>,
    /// Coefficient of the order penalty (>= 0).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    beta: f64,
    /// Number of agents (2..=8).
    #[arg(long, default_value_t = 3)]
    agents: usize,
    /// What the observation says about the order: none (the paper's), inferred or oracle
    /// (a checkpoint must be played with the context it was trained with).
    #[arg(long, default_value = "none")]
    context: String,
    /// Append the direction to each agent's own landmark to its observation (as trained).
    #[arg(long)]
    goal_direction: bool,
    /// Trace CSV to write.
    #[arg(long)]
    out: PathBuf,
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

/// Build a world for `--agents`, `--beta`, `--task`, naming the flag at fault.
pub fn build_env(agents: usize, beta: f64, context: &str, goal_direction: bool, task: usize) -> Result<Env> {
    chrono_env::task::check_agents("agents", agents).map_err(|e| arg_error("agents", e))?;
    let t = Task::from_index(agents, task).map_err(|e| arg_error("task", e))?;
    let context = OrderContext::parse(context).map_err(|e| arg_error("context", e))?;
    let sp = ScenarioParams { n_agents: agents, beta, context, goal_direction, ..Default::default() };
    sp.validate().map_err(|e| {
        let name = e.parts().map_or(String::new(), |(key, _, _)| key.to_string());
        arg_error(&name, e)
    })?;
    EnvConfig { scenario: sp, ..Default::default() }.init(t).map_err(|e| Usage(e.to_string()).into())
}

/// Run `chrono rollout`.
pub fn run(a: Args) -> Result<()> {
    let mut env = build_env(a.agents, a.beta, &a.context, a.goal_direction, a.task)?;
    if a.episodes == 0 {
        return Err(Usage("--episodes 0: must be at least 1".into()).into());
    }
    let mut policy = a.policy.build(&env, &a.planner.choice(a.agents, a.planner_task)?)?;
    // SIGINT / SIGTERM end the rollout between episodes, through the normal path out, so the
    // partial trace (a temp file beside --out) is removed and --out is left as it was.
    signals::install();
    let mut file = chrono_files::OutputFile::create(&a.out).map_err(|e| output_error("--out", e))?;
    let (mut env_rng, mut policy_rng) = rollout_rngs(a.seed);
    let mut trace = Trace::new(file.writer());
    let mut ro = Rollout::new(&env);
    let mut total = 0.0;
    for k in 0..a.episodes {
        if let Some(sig) = signals::received() {
            drop(trace);
            drop(file);
            eprintln!("stopped by {} after {k} episodes; --out {} not written", signals::name(sig), a.out.display());
            std::process::exit(signals::exit_code(sig));
        }
        total += ro.episode(&mut env, &mut policy, &mut trace, &mut env_rng, &mut policy_rng).team_return;
        if trace.failed() {
            break;
        }
    }
    if let Some(e) = trace.take_error() {
        return Err(anyhow::anyhow!("--out {}: write: {e}", a.out.display()));
    }
    file.commit().map_err(|e| output_error("--out", e))?;
    println!(
        "{} episodes of task {} ({} policy, beta {}): mean team return {:.4}; trace in {}",
        a.episodes,
        a.task,
        a.policy.name(),
        a.beta,
        total / a.episodes as f64,
        a.out.display()
    );
    Ok(())
}
