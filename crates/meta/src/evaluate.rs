//! Evaluation on fixed episodes: every evaluation point of every run, and every reference
//! policy, plays the same resets, so differences are the policies' and not the episodes'.

use chrono_env::{Env, Policy, Rollout, Task};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check, Result};
use crate::stats::{try_summarize, Summary};

/// How a policy is evaluated. A TOML `[eval]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct EvalConfig {
    /// Episodes per task per evaluation point. Default 100 (enough for a 95% interval of about
    /// +-1.5 on a team return of about -40; one evaluation costs about 2 ms).
    pub episodes: usize,
    /// Seed of the evaluation resets; fixed across runs on purpose (not the run seed).
    /// Default 20_230_916.
    pub seed: u64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig { episodes: 100, seed: 20_230_916 }
    }
}

impl EvalConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        check((1..=100_000).contains(&self.episodes), "eval.episodes", self.episodes, "must be between 1 and 100000")
    }

    /// The reset stream of evaluation episode `k` (independent of everything else).
    pub fn episode_rng(&self, k: usize) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::seed_from_u64(self.seed);
        r.set_stream(k as u64);
        r
    }
}

/// Play `cfg.episodes` fixed episodes of each of `tasks` with `policy` and summarize the team
/// returns (one sample per episode, all tasks pooled). The env's task is restored afterwards.
pub fn evaluate<P: Policy>(env: &mut Env, tasks: &[Task], policy: &mut P, cfg: &EvalConfig) -> Result<Summary> {
    try_summarize(&evaluate_returns(env, tasks, policy, cfg)?)
}

/// The team return of every episode [`evaluate`] plays, task by task, episode by episode: for
/// paired comparisons of two policies on the same episodes.
pub fn evaluate_returns<P: Policy>(
    env: &mut Env,
    tasks: &[Task],
    policy: &mut P,
    cfg: &EvalConfig,
) -> Result<Vec<f64>> {
    let keep = *env.task();
    let mut ro = Rollout::new(env);
    let mut returns = Vec::with_capacity(tasks.len() * cfg.episodes);
    for task in tasks {
        env.set_task(*task)?;
        for k in 0..cfg.episodes {
            let mut env_rng = cfg.episode_rng(k);
            // Policies that draw (random) get their own fixed stream too.
            let mut policy_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x9e37_79b9_7f4a_7c15);
            policy_rng.set_stream(k as u64);
            returns.push(ro.episode(env, policy, &mut (), &mut env_rng, &mut policy_rng).team_return);
        }
    }
    env.set_task(keep)?;
    Ok(returns)
}
