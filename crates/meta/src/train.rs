//! Training one MADDPG on one task (or, for domain randomization, on a task drawn per episode),
//! with an evaluation row every `eval_every` episodes.

use std::time::Instant;

use chrono_env::{Env, Flow, Rollout, Task};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::evaluate::{evaluate, EvalConfig};
use crate::gate::{GateConfig, GateState};
use crate::learner::Learner;
use crate::state::TrainState;
use crate::stats::Summary;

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
/// library talks to the outside. Returning `Flow::Stop` ends training after the current unit
/// (episode or epoch), without an extra row.
pub trait Reporter {
    /// A new evaluation row.
    fn row(&mut self, row: &EvalRow) -> Result<Flow>;
    /// Called after every training episode.
    fn progress(&mut self, _episodes: u64, _env_steps: u64) -> Flow {
        Flow::Continue
    }
    /// Called after every unit (episode or epoch), after its row if it had one, with the whole
    /// training state: a reporter that writes checkpoints saves it here when it wants to.
    fn checkpoint(&mut self, _state: &TrainState) -> Result<()> {
        Ok(())
    }
}

/// Hand `row` to the reporter (a resumed run passes none for the row it already wrote).
pub(crate) fn emit(row: EvalRow, reporter: Option<&mut dyn Reporter>) -> Result<(EvalRow, Flow)> {
    let flow = match reporter {
        Some(rep) => rep.row(&row)?,
        None => Flow::Continue,
    };
    Ok((row, flow))
}

/// How long and how often. A TOML `[train]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct TrainConfig {
    /// Training episodes. Default 3000.
    pub episodes: u64,
    /// Episodes between evaluation rows (a row is also written before training). Default 25.
    pub eval_every: u64,
    /// Episodes between saved training states (`chrono train --resume`); 0 = none but the
    /// first and the one written when stopped. Default 250 (a state costs ~70 ms of fsyncs
    /// here, docs/implementation-details.md).
    pub checkpoint_every: u64,
    /// Evaluation-gated updates (fine-tuning sets it from `[finetune]`; not a `[train]` key).
    #[serde(skip)]
    pub gate: GateConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig { episodes: 3000, eval_every: 25, checkpoint_every: 250, gate: GateConfig::default() }
    }
}

impl TrainConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        check(self.episodes >= 1, "train.episodes", self.episodes, "must be at least 1")?;
        check(self.eval_every >= 1, "train.eval-every", self.eval_every, "must be at least 1")?;
        self.gate.validate()
    }
}

/// Train `learner` for `cfg.episodes` episodes. Each episode plays one of `tasks` (drawn
/// uniformly from the run's task stream when there are several: domain randomization);
/// evaluation is on `eval_tasks`. Returns the last evaluation row. (A wrapper of
/// [`train_from`] from a fresh [`TrainState`]; `learner` is cloned into it once.)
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
    let mut state = TrainState::train(learner.clone(), seed);
    let last = train_from(&mut state, env, tasks, eval_tasks, cfg, eval, reporter);
    if let Some(slot) = state.slots.pop() {
        *learner = slot.learner;
    }
    last
}

/// Continue single-task training from `state` (fresh from [`TrainState::train`], or loaded)
/// until `cfg.episodes` episodes are done or the reporter says stop. A fresh state reports a
/// row before training; a resumed one continues after its last unit, so the rows it reports
/// are exactly those an uninterrupted run would have reported from there. After every
/// episode the reporter gets [`Reporter::progress`], the row (every `eval_every` episodes, at
/// the end and when stopping) and then [`Reporter::checkpoint`] with the state.
#[allow(clippy::too_many_arguments)]
pub fn train_from(
    state: &mut TrainState,
    env: &mut Env,
    tasks: &[Task],
    eval_tasks: &[Task],
    cfg: &TrainConfig,
    eval: &EvalConfig,
    reporter: &mut dyn Reporter,
) -> Result<EvalRow> {
    cfg.validate()?;
    eval.validate()?;
    if state.slots.len() != 1 || state.theta.is_some() {
        return Err(Error::Report(format!(
            "a single-task training state has one learner and no theta, this one has {} learners{}",
            state.slots.len(),
            if state.theta.is_some() { " and a theta" } else { "" }
        )));
    }
    let start = Instant::now();
    let wall0 = state.wall_s;
    let mut rollout = Rollout::new(env);
    let base = state.base;
    let row = |learner: &Learner, env: &mut Env, reporter: Option<&mut dyn Reporter>| -> Result<(EvalRow, Flow)> {
        let s = evaluate(env, eval_tasks, &mut learner.greedy_policy(), eval)?;
        let r = EvalRow {
            episodes: learner.episodes - base.episodes,
            env_steps: learner.env_steps - base.env_steps,
            updates: learner.maddpg.updates() - base.updates,
            wall_s: wall0 + start.elapsed().as_secs_f64(),
            eval: s,
        };
        emit(r, reporter)
    };
    if cfg.gate.every > 0 && tasks.len() != 1 {
        return Err(Error::Report(format!("a gate compares policies on one task, this run has {}", tasks.len())));
    }
    if cfg.gate.every > 0 && state.gate.is_none() {
        if state.done > 0 {
            return Err(Error::Report("a gated run resumed from a state saved without its gate".into()));
        }
        state.gate = Some(GateState::new(&state.slots[0].learner));
    }
    let (mut last, mut flow) = if state.done == 0 {
        row(&state.slots[0].learner, env, Some(reporter))?
    } else {
        // Resumed: the row of this unit is already out; recompute it only as the return value.
        row(&state.slots[0].learner, env, None)?
    };
    while flow == Flow::Continue && state.done < cfg.episodes {
        let TrainState { slots, tasks: task_rng, gate, done, .. } = &mut *state;
        let slot = &mut slots[0];
        match gate {
            // A comparison episode (a gated run has one task, checked above).
            Some(g) if g.due(&cfg.gate, *done, cfg.episodes) => {
                env.set_task(tasks[0])?;
                g.step(&cfg.gate, &mut slot.learner, env, &mut rollout, &slot.rngs.env)?;
            }
            _ => {
                if tasks.len() > 1 {
                    env.set_task(tasks[task_rng.random_range(0..tasks.len())])?;
                } else {
                    env.set_task(tasks[0])?;
                }
                slot.learner.train_episode(env, &mut rollout, &mut slot.rngs)?;
            }
        }
        let (done, steps) = (slot.learner.episodes - base.episodes, slot.learner.env_steps - base.env_steps);
        state.done = done;
        flow = reporter.progress(done, steps);
        // A stop adds no row of its own: a resumed run then reports exactly the rows of an
        // uninterrupted one.
        if done % cfg.eval_every == 0 || done == cfg.episodes {
            let (r, f) = row(&state.slots[0].learner, env, Some(reporter))?;
            last = r;
            if flow == Flow::Continue {
                flow = f;
            }
        }
        state.wall_s = wall0 + start.elapsed().as_secs_f64();
        reporter.checkpoint(state)?;
    }
    Ok(last)
}
