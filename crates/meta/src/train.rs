//! Training one MADDPG on one task (or, for domain randomization, on a task drawn per episode),
//! with an evaluation row every `eval_every` episodes.

use std::time::Instant;

use chrono_env::{Env, Flow, Rollout, Task};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check, Result};
use crate::evaluate::{evaluate, EvalConfig};
use crate::learner::Learner;
use crate::stats::Summary;
use crate::streams::{stream, Rngs, Stream};

/// One evaluation row of a learning curve.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// Training episodes (or epochs, for META) completed.
    pub episodes: u64,
    /// Env steps taken by training so far.
    pub env_steps: u64,
    /// Gradient updates (of all agents) so far.
    pub updates: u64,
    /// Wall-clock seconds since the start of training.
    pub wall_s: f64,
    /// Team return on the fixed evaluation episodes.
    pub eval: Summary,
}

/// Where evaluation rows and progress go (CSV, progress bar, stop flag): the one place the
/// library talks to the outside. Returning `Flow::Stop` ends training after the current step.
pub trait Reporter {
    /// A new evaluation row.
    fn row(&mut self, row: &EvalRow) -> Result<Flow>;
    /// Called after every training episode.
    fn progress(&mut self, _episodes: u64, _env_steps: u64) -> Flow {
        Flow::Continue
    }
}

/// How long and how often. A TOML `[train]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct TrainConfig {
    /// Training episodes. Default 3000.
    pub episodes: u64,
    /// Episodes between evaluation rows (a row is also written before training). Default 25.
    pub eval_every: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig { episodes: 3000, eval_every: 25 }
    }
}

impl TrainConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        check(self.episodes >= 1, "train.episodes", self.episodes, "must be at least 1")?;
        check(self.eval_every >= 1, "train.eval-every", self.eval_every, "must be at least 1")
    }
}

/// Train `learner` for `cfg.episodes` episodes. Each episode plays one of `tasks` (drawn
/// uniformly from the run's task stream when there are several: domain randomization);
/// evaluation is on `eval_tasks`. Returns the last evaluation row.
#[allow(clippy::too_many_arguments)]
pub fn train(
    learner: &mut Learner,
    env: &mut Env,
    tasks: &[Task],
    eval_tasks: &[Task],
    cfg: &TrainConfig,
    eval: &EvalConfig,
    seed: u64,
    reporter: &mut dyn Reporter,
) -> Result<EvalRow> {
    cfg.validate()?;
    eval.validate()?;
    let start = Instant::now();
    let mut rngs = Rngs::new(seed, 0);
    let mut task_rng = stream(seed, Stream::Tasks, 0);
    let mut rollout = Rollout::new(env);
    // Counters of this call (a fine-tuned checkpoint arrives with its pre-training updates).
    let (base_updates, base_steps, base_episodes) = (learner.maddpg.updates(), learner.env_steps, learner.episodes);
    let row = |learner: &Learner, env: &mut Env, reporter: &mut dyn Reporter| -> Result<(EvalRow, Flow)> {
        let s = evaluate(env, eval_tasks, &mut learner.greedy_policy(), eval)?;
        let r = EvalRow {
            episodes: learner.episodes - base_episodes,
            env_steps: learner.env_steps - base_steps,
            updates: learner.maddpg.updates() - base_updates,
            wall_s: start.elapsed().as_secs_f64(),
            eval: s,
        };
        let flow = reporter.row(&r)?;
        Ok((r, flow))
    };
    let (mut last, mut flow) = row(learner, env, reporter)?;
    while flow == Flow::Continue && learner.episodes - base_episodes < cfg.episodes {
        if tasks.len() > 1 {
            env.set_task(tasks[task_rng.random_range(0..tasks.len())])?;
        } else {
            env.set_task(tasks[0])?;
        }
        learner.train_episode(env, &mut rollout, &mut rngs)?;
        let done = learner.episodes - base_episodes;
        flow = reporter.progress(done, learner.env_steps - base_steps);
        if done % cfg.eval_every == 0 || done == cfg.episodes || flow == Flow::Stop {
            let (r, f) = row(learner, env, reporter)?;
            last = r;
            if flow == Flow::Continue {
                flow = f;
            }
        }
    }
    Ok(last)
}
