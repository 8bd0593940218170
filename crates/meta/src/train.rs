//! Training one MADDPG on one task (or, for domain randomization, on a task drawn per episode),
//! with an evaluation row every `eval_every` episodes.

use chrono_env::{Env, Rollout, Task};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::evaluate::{evaluate, EvalConfig};
use crate::gate::{GateConfig, GateState};
use crate::learner::Learner;
use crate::protocol::{run_units, UnitLearner};
use crate::reporter::{EvalRow, Units};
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
    reporter: &mut dyn Units<TrainState>,
) -> Result<EvalRow> {
    let mut state = TrainState::train(learner.clone(), seed);
    let last = train_from(&mut state, env, tasks, eval_tasks, cfg, eval, reporter);
    if let Shape::SingleTask(single) = state.shape {
        *learner = single.slot.learner;
    }
    last
}

/// Continue single-task training from `state` (fresh from [`TrainState::train`], or loaded)
/// until `cfg.episodes` episodes are done or the reporter says stop: the protocol's
/// [`run_units`] with an episode of MADDPG (or a gate's comparison episode) as the unit.
#[allow(clippy::too_many_arguments)]
pub fn train_from(
    state: &mut TrainState,
    env: &mut Env,
    tasks: &[Task],
    eval_tasks: &[Task],
    cfg: &TrainConfig,
    eval: &EvalConfig,
    reporter: &mut dyn Units<TrainState>,
) -> Result<EvalRow> {
    cfg.validate()?;
    eval.validate()?;
    let base = state.single_task(PROTOCOL)?.base;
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
    let rollout = Rollout::new(env);
    let mut episodes = Episodes { state, env, rollout, tasks, eval_tasks, cfg, eval, base };
    run_units(&mut episodes, cfg.episodes, cfg.eval_every, reporter)
}

/// What errors call this protocol.
const PROTOCOL: &str = "single-task training";

/// MADDPG's side of single-task training: a unit is one exploring episode of one world (on a
/// task drawn from the task stream when there are several), or a gate's comparison episode.
struct Episodes<'a> {
    state: &'a mut TrainState,
    env: &'a mut Env,
    rollout: Rollout,
    tasks: &'a [Task],
    eval_tasks: &'a [Task],
    cfg: &'a TrainConfig,
    eval: &'a EvalConfig,
    /// The learner's counters when training started: rows count from there.
    base: Base,
}

impl Episodes<'_> {
    fn single(&mut self) -> Result<&mut SingleTask> {
        self.state.single_task(PROTOCOL)
    }
}

impl UnitLearner for Episodes<'_> {
    type Error = Error;
    type State = TrainState;

    fn done(&self) -> u64 {
        self.state.done
    }
    fn env_steps(&self) -> u64 {
        self.state.slots()[0].learner.env_steps - self.base.env_steps
    }
    fn wall_s(&self) -> f64 {
        self.state.wall_s
    }
    fn set_wall_s(&mut self, secs: f64) {
        self.state.wall_s = secs;
    }
    fn state(&self) -> &TrainState {
        self.state
    }

    fn unit(&mut self, units: u64) -> Result<()> {
        let (cfg, tasks, base) = (self.cfg, self.tasks, self.base);
        let TrainState { shape: Shape::SingleTask(SingleTask { slot, gate, .. }), tasks: task_rng, done, .. } =
            &mut *self.state
        else {
            // Checked by `train_from`; training does not change a state's shape.
            return Err(Error::Report(format!("{PROTOCOL} continues a single-task state")));
        };
        match gate {
            // A comparison episode (a gated run has one task, checked by `train_from`).
            Some(g) if g.due(&cfg.gate, *done, units) => {
                self.env.set_task(tasks[0])?;
                g.step(&cfg.gate, &mut slot.learner, self.env, &mut self.rollout, &slot.rngs.env)?;
            }
            _ => {
                if tasks.len() > 1 {
                    self.env.set_task(tasks[task_rng.random_range(0..tasks.len())])?;
                } else {
                    self.env.set_task(tasks[0])?;
                }
                slot.learner.train_episode(self.env, &mut self.rollout, &mut slot.rngs)?;
            }
        }
        *done = slot.learner.episodes - base.episodes;
        Ok(())
    }

    fn row(&mut self, wall_s: f64) -> Result<EvalRow> {
        let (eval_tasks, eval, base) = (self.eval_tasks, self.eval, self.base);
        let learner = &self.single()?.slot.learner;
        let mut policy = learner.greedy_policy();
        let (episodes, env_steps, updates) = (
            learner.episodes - base.episodes,
            learner.env_steps - base.env_steps,
            learner.maddpg.updates() - base.updates,
        );
        let s = evaluate(self.env, eval_tasks, &mut policy, eval)?;
        Ok(EvalRow { episodes, env_steps, updates, wall_s, eval: s })
    }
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
