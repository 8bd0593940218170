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
use crate::reporter::{emit, EvalRow, Reporter};
use crate::state::{Base, Shape, SingleTask, Slot, TrainState};
use crate::streams::{stream, Rngs, Stream};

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
    if let Shape::SingleTask(single) = state.shape {
        *learner = single.slot.learner;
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
    const PROTOCOL: &str = "single-task training";
    let base = state.single_task(PROTOCOL)?.base;
    let start = Instant::now();
    let wall0 = state.wall_s;
    let mut rollout = Rollout::new(env);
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
    let resumed = state.done > 0;
    let single = state.single_task(PROTOCOL)?;
    if cfg.gate.every > 0 && single.gate.is_none() {
        if resumed {
            return Err(Error::Report("a gated run resumed from a state saved without its gate".into()));
        }
        single.gate = Some(GateState::new(&single.slot.learner));
    }
    let (mut last, mut flow) = if resumed {
        // Resumed: the row of this unit is already out; recompute it only as the return value.
        row(&single.slot.learner, env, None)?
    } else {
        row(&single.slot.learner, env, Some(reporter))?
    };
    while flow == Flow::Continue && state.done < cfg.episodes {
        let TrainState { shape: Shape::SingleTask(SingleTask { slot, gate, .. }), tasks: task_rng, done, .. } =
            &mut *state
        else {
            // Checked above; training does not change a state's shape.
            return Err(Error::Report(format!("{PROTOCOL} continues a single-task state")));
        };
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
        let (units, steps) = (slot.learner.episodes - base.episodes, slot.learner.env_steps - base.env_steps);
        *done = units;
        flow = reporter.progress(units, steps);
        // A stop adds no row of its own: a resumed run then reports exactly the rows of an
        // uninterrupted one.
        if units % cfg.eval_every == 0 || units == cfg.episodes {
            let (r, f) = row(&slot.learner, env, Some(reporter))?;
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

impl TrainState {
    /// The start of single-task training (or fine-tuning) of `learner` with run seed `seed`.
    pub fn train(learner: Learner, seed: u64) -> Self {
        let base = Base { updates: learner.maddpg.updates(), env_steps: learner.env_steps, episodes: learner.episodes };
        TrainState {
            done: 0,
            tasks: stream(seed, Stream::Tasks, 0),
            wall_s: 0.0,
            shape: Shape::SingleTask(SingleTask { slot: Slot { learner, rngs: Rngs::new(seed, 0) }, base, gate: None }),
        }
    }
}
