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

use std::time::Instant;

use chrono_env::{EnvConfig, Flow, Task};
use chrono_meta::{EvalConfig, EvalRow};

use crate::config::MappoBudget;
use crate::driver::{report_unit, Units};
use crate::error::Result;
use crate::mappo_state::MappoState;

/// Continue `st` (fresh from [`MappoState::new`], or loaded) until `budget.iterations` are done
/// or the reporter says stop, evaluating on `task`'s episodes of `eval`. A fresh state reports
/// a row before training; a resumed one continues after its last unit, so the rows it reports
/// are exactly those an uninterrupted run would have reported from there. After every
/// iteration the reporter gets [`Units::progress`], the row (every `eval_every` iterations and
/// at the end) and then [`Units::checkpoint`] with the state.
pub fn train_from(
    st: &mut MappoState,
    env: &EnvConfig,
    task: Task,
    budget: &MappoBudget,
    eval: &EvalConfig,
    rep: &mut dyn Units<MappoState>,
) -> Result<EvalRow> {
    let start = Instant::now();
    let wall0 = st.wall_s;
    let row = |st: &MappoState| -> Result<EvalRow> {
        let mut actor = st.learner.actor(true)?;
        let returns = chrono_mappo::evaluate_batched(env, task, eval.episodes, eval.seed, &mut actor)?;
        Ok(EvalRow {
            episodes: st.done,
            env_steps: st.env_steps,
            updates: st.learner.updates() - st.base_updates,
            wall_s: wall0 + start.elapsed().as_secs_f64(),
            eval: chrono_meta::stats::try_summarize(&returns)?,
        })
    };
    let mut last = row(st)?;
    // Resumed: the row of this unit is already out; it is only the return value.
    let mut flow = if st.done > 0 { Flow::Continue } else { rep.row(&last)? };
    while flow == Flow::Continue && st.done < budget.iterations {
        let scale = st.learner.config().lr_scale(st.done, budget.iterations);
        st.learner.set_lr_scale(scale);
        st.learner.set_actor_updates(st.done >= budget.value_warmup);
        let MappoState { learner, env: worlds, rollout, policy, minibatch, .. } = st;
        let s = learner.iterate(worlds, rollout, policy, minibatch)?;
        st.env_steps += s.env_steps;
        st.done += 1;
        let every = (budget.eval_every, budget.iterations);
        flow = report_unit(rep, (st.done, st.env_steps), every, &mut last, || row(st))?;
        st.wall_s = wall0 + start.elapsed().as_secs_f64();
        rep.checkpoint(st)?;
    }
    Ok(last)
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
