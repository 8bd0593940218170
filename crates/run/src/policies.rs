//! The policies a run, a rollout or a render can be given by name: the references (stand
//! still, random, the scripted controller with the true or the inferred order, the order-aware
//! planner) and trained checkpoints.
use std::path::{Path, PathBuf};
use std::str::FromStr;

use chrono_env::{
    Env, OrderContext, PlannerConfig, Policy, RandomPolicy, ScenarioParams, ScriptedPolicy, Task, ZeroPolicy,
};

use crate::config::LearnerKind;
use crate::error::{checkpoint_error, Error, Result};

/// A policy by name (`--policy`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyName {
    /// Every agent stands still.
    Zero,
    /// Uniform random actions.
    Random,
    /// The scripted controller with the true order.
    Scripted,
    /// The scripted controller reading the order inferred from rewards (needs an inferred context).
    ScriptedInferred,
    /// The order-aware planner (an oracle of the dynamics and the order).
    Planner,
    /// The actors of a trained checkpoint, without noise.
    Checkpoint(PathBuf),
}

impl FromStr for PolicyName {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "zero" => PolicyName::Zero,
            "random" => PolicyName::Random,
            "scripted" => PolicyName::Scripted,
            "scripted-inferred" => PolicyName::ScriptedInferred,
            "planner" => PolicyName::Planner,
            // A path: checked when the policy is built, so a command can be parsed before the
            // checkpoint it names exists.
            path => PolicyName::Checkpoint(PathBuf::from(path)),
        })
    }
}

impl PolicyName {
    /// The name as `--policy` takes it.
    pub fn name(&self) -> String {
        match self {
            PolicyName::Zero => "zero".into(),
            PolicyName::Random => "random".into(),
            PolicyName::Scripted => "scripted".into(),
            PolicyName::ScriptedInferred => "scripted-inferred".into(),
            PolicyName::Planner => "planner".into(),
            PolicyName::Checkpoint(p) => p.display().to_string(),
        }
    }
}

impl std::fmt::Display for PolicyName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// What the planner is built with: its budget, and the order it plans for (`None`: the order
/// the world scores; another order is the planner planning for the wrong order).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlannerChoice {
    /// The budget.
    pub config: PlannerConfig,
    /// The order planned for.
    pub order: Option<Task>,
}

impl PolicyName {
    /// The policy for `env` (its task, beta and observation); a checkpoint must fit the
    /// world's agents and observation, else the error says which flags it fits.
    pub fn build(&self, env: &Env, planner: &PlannerChoice) -> Result<Box<dyn Policy>> {
        let task = *env.task();
        let beta = env.config().scenario.beta;
        let context = env.config().scenario.context;
        Ok(match self {
            PolicyName::Random => Box::new(RandomPolicy),
            PolicyName::Zero => Box::new(ZeroPolicy),
            PolicyName::Scripted => Box::new(ScriptedPolicy::new(task, beta)),
            PolicyName::Planner => Box::new(planner.config.init(env.config(), planner.order.unwrap_or(task))?),
            PolicyName::ScriptedInferred => {
                if context != OrderContext::Inferred {
                    return Err(Error::Usage(format!(
                        "--policy scripted-inferred: reads the inferred order, needs --context inferred (got {})",
                        context.name()
                    )));
                }
                Box::new(ScriptedPolicy::order_free(task, &env.config().scenario)?)
            }
            PolicyName::Checkpoint(path) => checkpoint_actors(path, env)?,
        })
    }
}

/// The noiseless actors of the checkpoint at `path` (MADDPG's actors, or MAPPO's shared
/// actor acting with its mean), checked against `env`.
fn checkpoint_actors(path: &Path, env: &Env) -> Result<Box<dyn Policy>> {
    if !path.is_file() {
        return Err(Error::Usage(format!(
            "--policy {}: must be random, zero, scripted, scripted-inferred, planner or a checkpoint file (none found at that path)",
            path.display()
        )));
    }
    let shown = path.display();
    if crate::checkpoints::learner_of(path) == Some(LearnerKind::Mappo) {
        let bytes = std::fs::read(path).map_err(|e| Error::Fault(format!("--policy {shown}: {e}")))?;
        let usage = |e: chrono_mappo::Error| Error::Usage(format!("--policy {shown}: {e}"));
        let (n, d, h) = chrono_mappo::state::read_dims(&bytes).map_err(usage)?;
        check_dims(path, env, n, d)?;
        let cfg = chrono_mappo::state::playing_config(&bytes).map_err(usage)?;
        debug_assert_eq!(cfg.hidden, h);
        let learner = chrono_mappo::Mappo::from_bytes(&cfg, &bytes, n, d).map_err(usage)?;
        return Ok(Box::new(learner.actor(true).map_err(usage)?));
    }
    let (n, d, h) = chrono_maddpg::read_dims(path).map_err(|e| checkpoint_error("--policy", e))?;
    check_dims(path, env, n, d)?;
    let mut p = chrono_maddpg::Checkpoint::load_actors(path, n, d, h).map_err(|e| checkpoint_error("--policy", e))?;
    p.set_noise_std(0.0);
    Ok(Box::new(p))
}

/// A usage error, naming the flags that would fit, when a checkpoint's `n` agents and `d`
/// observation floats per agent do not fit `env`.
fn check_dims(path: &Path, env: &Env, n: usize, d: usize) -> Result<()> {
    let task = *env.task();
    let context = env.config().scenario.context;
    let shown = path.display();
    if n != task.n_agents() {
        return Err(Error::Usage(format!(
            "--policy {shown}: the checkpoint has {n} agents, the rollout {} (use --agents {n})",
            task.n_agents()
        )));
    }
    if d != env.obs_dim() {
        let with = |context, goal_direction| {
            ScenarioParams { n_agents: n, context, goal_direction, ..Default::default() }.obs_dim()
        };
        let fits = [
            (OrderContext::None, false, "--context none"),
            (OrderContext::Inferred, false, "--context inferred or oracle"),
            (OrderContext::None, true, "--context none --goal-direction"),
            (OrderContext::Inferred, true, "--context inferred or oracle --goal-direction"),
        ]
        .into_iter()
        .find(|&(c, g, _)| with(c, g) == d)
        .map_or("no observation of this build", |(_, _, flags)| flags);
        return Err(Error::Usage(format!(
            "--policy {shown}: the checkpoint's actors read {d} floats per agent, this rollout's \
             observation has {} (--context {}); the checkpoint fits {fits}",
            env.obs_dim(),
            context.name()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back() {
        // The names `PolicyName::from_str` takes besides a checkpoint path.
        for name in ["zero", "random", "scripted", "scripted-inferred", "planner"] {
            assert_eq!(name.parse::<PolicyName>().unwrap().name(), name);
        }
        let env = chrono_env::EnvConfig::default().init(chrono_env::Task::from_index(3, 4).unwrap()).unwrap();
        let e = "scriptd".parse::<PolicyName>().unwrap().build(&env, &PlannerChoice::default()).err().unwrap();
        assert!(e.is_usage() && e.to_string().starts_with("--policy scriptd: must be random"), "{e}");
    }
}
