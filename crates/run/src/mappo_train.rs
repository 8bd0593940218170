//! MAPPO's protocol for `chrono train` (one task from random weights) and `chrono eval`
//! (fine-tuning a MAPPO checkpoint, or random weights, on one task): PPO iterations on the
//! batched world, the deterministic actor (its mean action) evaluated on the run's fixed
//! evaluation episodes before the first iteration and every `eval-every` iterations, the
//! learning rate annealed linearly over the run's iterations (`mappo.anneal-lr`), the actor held
//! for the first `value-warmup` of them.
//!
//! The unit is one PPO iteration: a rollout of `mappo.envs` worlds for `mappo.rollout-steps`
//! steps (`envs * rollout-steps` env steps, `envs * rollout-steps / env.episode-len`
//! episodes), then `mappo.epochs` passes of `mappo.minibatches` updates. A fine-tuning's
//! budget is counted the same way (`[mappo-finetune]`), not in MADDPG's episodes of one world:
//! one iteration at the preset's 256 worlds plays 256 episodes, 6,400 env steps.

use chrono_env::{EnvConfig, Task};
use chrono_meta::{run_units, EvalConfig, EvalRow, UnitLearner, Units};

use crate::config::MappoBudget;
use crate::error::{Error, Result};
use crate::mappo_state::MappoState;

/// Continue `st` (fresh from [`MappoState::new`], or loaded) until `budget.iterations` are done
/// or the reporter says stop, evaluating on `task`'s episodes of `eval`: chrono-meta's
/// [`run_units`] (the protocol every learner trains and fine-tunes with) with a PPO iteration
/// as the unit.
pub fn train_from(
    st: &mut MappoState,
    env: &EnvConfig,
    task: Task,
    budget: &MappoBudget,
    eval: &EvalConfig,
    rep: &mut dyn Units<MappoState>,
) -> Result<EvalRow> {
    run_units(&mut Iterations { st, env, task, budget, eval }, budget.iterations, budget.eval_every, rep)
}

/// MAPPO's side of single-task training: a unit is one PPO iteration, with the learning rates
/// annealed over the run's iterations and the actor held for the first `value-warmup`.
struct Iterations<'a> {
    st: &'a mut MappoState,
    env: &'a EnvConfig,
    task: Task,
    budget: &'a MappoBudget,
    eval: &'a EvalConfig,
}

impl UnitLearner for Iterations<'_> {
    type Error = Error;
    type State = MappoState;

    fn done(&self) -> u64 {
        self.st.done
    }
    fn env_steps(&self) -> u64 {
        self.st.env_steps
    }
    fn wall_s(&self) -> f64 {
        self.st.wall_s
    }
    fn set_wall_s(&mut self, secs: f64) {
        self.st.wall_s = secs;
    }
    fn state(&self) -> &MappoState {
        self.st
    }

    fn unit(&mut self, units: u64) -> Result<()> {
        let st = &mut *self.st;
        let scale = st.learner.config().lr_scale(st.done, units);
        st.learner.set_lr_scale(scale);
        st.learner.set_actor_updates(st.done >= self.budget.value_warmup);
        let MappoState { learner, env: worlds, rollout, policy, minibatch, .. } = st;
        let s = learner.iterate(worlds, rollout, policy, minibatch)?;
        st.env_steps += s.env_steps;
        st.done += 1;
        Ok(())
    }

    fn row(&mut self, wall_s: f64) -> Result<EvalRow> {
        let st = &*self.st;
        let mut actor = st.learner.actor(true)?;
        let returns =
            chrono_mappo::evaluate_batched(self.env, self.task, self.eval.episodes, self.eval.seed, &mut actor)?;
        Ok(EvalRow {
            episodes: st.done,
            env_steps: st.env_steps,
            updates: st.learner.updates() - st.base_updates,
            wall_s,
            eval: chrono_meta::stats::try_summarize(&returns)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use chrono_env::{PerWorld, ScriptedPolicy, Task};
    use chrono_meta::EvalConfig;

    /// MAPPO's batched evaluation plays the episodes `references.csv` scores the scripted
    /// controller on (chrono-meta's single-world evaluation): the same returns, episode by
    /// episode, so a MAPPO curve and its yardsticks compare like with like.
    #[test]
    fn the_batched_evaluation_plays_the_references_episodes() {
        let env = chrono_env::EnvConfig::default();
        let task = Task::from_index(3, 4).unwrap();
        let eval = EvalConfig { episodes: 7, ..Default::default() };
        let mut scripted = PerWorld::new(ScriptedPolicy::new(task, env.scenario.beta));
        let batched = chrono_mappo::evaluate_batched(&env, task, eval.episodes, eval.seed, &mut scripted).unwrap();
        let mut single = env.init(task).unwrap();
        let mut policy = ScriptedPolicy::new(task, env.scenario.beta);
        let one = chrono_meta::evaluate_returns(&mut single, &[task], &mut policy, &eval).unwrap();
        assert_eq!(batched, one);
    }
}
