//! MAPPO's pre-training on the training tasks for `chrono train` (`run.learner = "mappo"`,
//! `run.kind = "meta"` or `"dr"`): MADDPG's pre-training protocol (chrono-meta's `pretrain`)
//! with PPO iterations for its episodes.
//!
//! Every epoch draws `pretrain.tasks-per-epoch` training tasks without replacement from the
//! task stream (chrono-meta's [`sample_tasks`], the same draws as a MADDPG run of the seed).
//! - META (first-order Reptile): each chosen task's learner starts from theta (its Adam
//!   moments kept from the task's last inner loop, or zeroed, by `pretrain.optimizer`, as
//!   MADDPG's META), runs `mappo-pretrain.iterations` PPO iterations on that task's worlds, and
//!   theta moves towards the results with chrono-meta's [`meta_step`] (eq. 11, `pretrain.form`,
//!   step size `pretrain.eps` annealed over the epochs). Every parameter is a meta parameter:
//!   the actor, its log-stds and the value.
//! - DR: one learner runs the same iterations on the chosen tasks in turn and is never reset.
//!
//! The unit is one epoch. Both learning rates are annealed linearly over the epochs
//! (`mappo.anneal-lr`, constant within an epoch). Evaluation: theta's deterministic actor (its
//! mean action) on the run's fixed evaluation episodes of every training task, pooled (as
//! MADDPG's pre-training), before the first epoch and every `pretrain.eval-every` epochs.

use std::time::Instant;

use chrono_env::{EnvConfig, Flow, Task};
use chrono_meta::{meta_step, sample_tasks, EvalConfig, EvalRow, Method, OptimizerMode, PretrainConfig};

use crate::config::MappoPretrain;
use crate::driver::{report_unit, Units};
use crate::error::Result;
use crate::fault;
use crate::mappo_pretrain_state::{InnerLearner, MappoPretrainState, TaskWorlds};

/// What a pre-training run reads from its config.
pub struct PretrainSpec<'a> {
    /// META or DR.
    pub method: Method,
    /// The world.
    pub env: &'a EnvConfig,
    /// The training tasks, in `tasks.train` order.
    pub tasks: &'a [Task],
    /// `[pretrain]`: epochs, tasks per epoch, evaluation, meta step, Adam moments, threads.
    pub pretrain: &'a PretrainConfig,
    /// `[mappo-pretrain]`: the inner loop.
    pub inner: &'a MappoPretrain,
    /// The run's evaluation episodes.
    pub eval: &'a EvalConfig,
}

/// Continue `st` (fresh from [`MappoPretrainState::new`], or loaded) until `pretrain.epochs`
/// are done or the reporter says stop. A fresh state reports a row before training; a resumed
/// one continues after its last epoch, so the rows it reports are exactly those an
/// uninterrupted run would have reported from there. After every epoch the reporter gets
/// [`Units::progress`], the row (every `eval-every` epochs and at the end) and then
/// [`Units::checkpoint`] with the state.
pub fn pretrain_from(
    st: &mut MappoPretrainState,
    spec: &PretrainSpec<'_>,
    rep: &mut dyn Units<MappoPretrainState>,
) -> Result<EvalRow> {
    let cfg = spec.pretrain;
    cfg.validate(spec.tasks.len())?;
    spec.eval.validate()?;
    let learners = crate::mappo_pretrain_state::inner_learners(spec.method, spec.tasks.len());
    if st.inner.len() != learners || st.worlds.len() != spec.tasks.len() {
        return Err(fault!(
            "a {:?} pre-training on {} tasks has {learners} learners and as many sets of worlds as tasks; this state has {} and {}",
            spec.method,
            spec.tasks.len(),
            st.inner.len(),
            st.worlds.len()
        ));
    }
    let start = Instant::now();
    let wall0 = st.wall_s;
    let row = |st: &MappoPretrainState| -> Result<EvalRow> {
        let mut actor = st.theta.actor(true)?;
        let mut returns = Vec::with_capacity(spec.tasks.len() * spec.eval.episodes);
        for &task in spec.tasks {
            returns.extend(chrono_mappo::evaluate_batched(
                spec.env,
                task,
                spec.eval.episodes,
                spec.eval.seed,
                &mut actor,
            )?);
        }
        Ok(EvalRow {
            episodes: st.done,
            env_steps: st.env_steps,
            updates: st.updates(),
            wall_s: wall0 + start.elapsed().as_secs_f64(),
            eval: chrono_meta::stats::try_summarize(&returns)?,
        })
    };
    let mut last = row(st)?;
    // Resumed: the row of this epoch is already out; it is only the return value.
    let mut flow = if st.done > 0 { Flow::Continue } else { rep.row(&last)? };
    while flow == Flow::Continue && st.done < cfg.epochs {
        let epoch = st.done;
        let chosen = sample_tasks(spec.tasks.len(), cfg.tasks_per_epoch, &mut st.tasks);
        let scale = st.theta.config().lr_scale(epoch, cfg.epochs);
        let MappoPretrainState { theta, inner, worlds, .. } = st;
        let steps = match spec.method {
            Method::Dr => {
                let one = &mut inner[0];
                one.learner.set_lr_scale(scale);
                let mut steps = 0;
                for &t in &chosen {
                    steps += iterate(one, &mut worlds[t], spec.inner.iterations)?;
                }
                *theta = one.learner.clone();
                steps
            }
            Method::Meta => {
                for &t in &chosen {
                    let l = &mut inner[t].learner;
                    l.params_mut().copy_from_slice(theta.params());
                    if cfg.optimizer == OptimizerMode::Fresh {
                        l.reset_optimizer();
                    }
                    l.set_lr_scale(scale);
                }
                let steps = inner_loops(inner, worlds, &chosen, spec.inner.iterations, cfg.threads)?;
                let phis: Vec<&[f32]> = chosen.iter().map(|&t| inner[t].learner.params()).collect();
                meta_step(theta.params_mut(), &phis, cfg.eps.at(epoch, cfg.epochs), cfg.form);
                if let Some(k) = theta.params().iter().position(|w| !w.is_finite()) {
                    let what = chrono_meta::learner::weight_name(theta.layout(), k);
                    return Err(chrono_meta::Error::NonFinite {
                        what: format!("meta {what}"),
                        place: format!("epoch {epoch}"),
                    }
                    .into());
                }
                steps
            }
        };
        st.env_steps += steps;
        st.done = epoch + 1;
        let every = (cfg.eval_every, cfg.epochs);
        flow = report_unit(rep, (st.done, st.env_steps), every, &mut last, || row(st))?;
        st.wall_s = wall0 + start.elapsed().as_secs_f64();
        rep.checkpoint(st)?;
    }
    Ok(last)
}

/// `k` PPO iterations of `one` on `w`; the env steps they took.
fn iterate(one: &mut InnerLearner, w: &mut TaskWorlds, k: u64) -> Result<u64> {
    let mut steps = 0;
    for _ in 0..k {
        steps += one.learner.iterate(&mut w.env, &mut w.rollout, &mut one.policy, &mut one.minibatch)?.env_steps;
    }
    Ok(steps)
}

/// META's inner loops: `k` iterations of the learner of each chosen task on its worlds, on up
/// to `threads` threads (0: one per chosen task). Each loop has its own learner, worlds and
/// streams, so the result is the same for any thread count.
fn inner_loops(
    inner: &mut [InnerLearner],
    worlds: &mut [TaskWorlds],
    chosen: &[usize],
    k: u64,
    threads: usize,
) -> Result<u64> {
    let mut work: Vec<(&mut InnerLearner, &mut TaskWorlds)> = inner
        .iter_mut()
        .zip(worlds.iter_mut())
        .enumerate()
        .filter(|(t, _)| chosen.contains(t))
        .map(|(_, pair)| pair)
        .collect();
    let threads = if threads == 0 { work.len() } else { threads.min(work.len()) };
    let run = |group: &mut [(&mut InnerLearner, &mut TaskWorlds)]| -> Result<u64> {
        group.iter_mut().try_fold(0, |n, (one, w)| Ok(n + iterate(one, w, k)?))
    };
    if threads <= 1 {
        return run(&mut work);
    }
    let per = work.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = work.chunks_mut(per).map(|group| scope.spawn(move || run(group))).collect();
        handles.into_iter().try_fold(0, |n, h| -> Result<u64> {
            Ok(n + h.join().map_err(|_| fault!("an inner loop's thread panicked"))??)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use chrono_env::EnvConfig;
    use chrono_mappo::MappoConfig;
    use chrono_meta::{stream, EpsSchedule, Form, Stream};

    /// Keeps the rows; never stops.
    struct Rows(Vec<EvalRow>);

    impl Units<MappoPretrainState> for Rows {
        fn row(&mut self, row: &EvalRow) -> chrono_meta::Result<Flow> {
            self.0.push(row.clone());
            Ok(Flow::Continue)
        }
        fn progress(&mut self, _: u64, _: u64) -> Flow {
            Flow::Continue
        }
        fn checkpoint(&mut self, _: &MappoPretrainState) -> chrono_meta::Result<()> {
            Ok(())
        }
    }

    /// Four worlds, 8-unit networks, one epoch of two minibatches: milliseconds per iteration.
    fn mappo() -> MappoConfig {
        MappoConfig { envs: 4, hidden: 8, epochs: 1, minibatches: 2, ..Default::default() }
    }

    fn tasks() -> Vec<Task> {
        (0..4).map(|t| Task::from_index(3, t).unwrap()).collect()
    }

    /// Pre-train `epochs` epochs of `method` with `pretrain` (its epochs overridden); the state.
    fn run(
        method: Method,
        pretrain: PretrainConfig,
        epochs: u64,
        iterations: u64,
    ) -> (MappoPretrainState, Vec<EvalRow>) {
        let env = EnvConfig::default();
        let tasks = tasks();
        let pretrain = PretrainConfig { epochs, eval_every: 1, ..pretrain };
        let inner = MappoPretrain { iterations };
        let eval = EvalConfig { episodes: 2, ..Default::default() };
        let spec = PretrainSpec { method, env: &env, tasks: &tasks, pretrain: &pretrain, inner: &inner, eval: &eval };
        let theta = mappo().init(3, chrono_env::obs_dim(3), &mut stream(7, Stream::Init, 0)).unwrap();
        let mut st = MappoPretrainState::new(method, theta, &env, &tasks, 7).unwrap();
        let mut rows = Rows(Vec::new());
        pretrain_from(&mut st, &spec, &mut rows).unwrap();
        (st, rows.0)
    }

    fn bytes(st: &MappoPretrainState) -> Vec<u8> {
        st.theta.to_bytes().unwrap()
    }

    #[test]
    fn meta_inner_loops_give_the_same_bits_on_any_thread_count() {
        let one = run(Method::Meta, PretrainConfig { threads: 1, ..Default::default() }, 2, 2).0;
        let three = run(Method::Meta, PretrainConfig { threads: 0, ..Default::default() }, 2, 2).0;
        assert_eq!(bytes(&one), bytes(&three));
        assert_eq!(one.env_steps, 2 * 3 * 2 * 4 * 25, "epochs x tasks x iterations x worlds x steps");
    }

    /// With one task per epoch, the mean form and eps = 1, Reptile's step lands theta on the
    /// inner loop's result; with eps = 0 theta never moves while the inner loops learn.
    #[test]
    fn theta_takes_the_reptile_step_towards_the_inner_loops() {
        let cfg = |eps: f64| PretrainConfig {
            tasks_per_epoch: 1,
            form: Form::Mean,
            eps: EpsSchedule { start: eps, end: eps },
            ..Default::default()
        };
        let (st, rows) = run(Method::Meta, cfg(1.0), 1, 2);
        let moved: Vec<&InnerLearner> = st.inner.iter().filter(|l| l.learner.updates() > 0).collect();
        assert_eq!(moved.len(), 1, "one task trained");
        // theta + (phi - theta) is phi up to f32 rounding.
        let gap =
            st.theta.params().iter().zip(moved[0].learner.params()).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
        assert!(gap < 1e-6, "theta is {gap} from the inner loop's result");
        assert_ne!(
            st.theta.params(),
            mappo().init(3, chrono_env::obs_dim(3), &mut stream(7, Stream::Init, 0)).unwrap().params()
        );
        assert_eq!(rows.iter().map(|r| r.episodes).collect::<Vec<_>>(), [0, 1]);
        let start = mappo().init(3, chrono_env::obs_dim(3), &mut stream(7, Stream::Init, 0)).unwrap();
        let (st, _) = run(Method::Meta, cfg(0.0), 2, 2);
        assert!(st.theta.params() == start.params(), "eps = 0: theta stays at its start");
        assert!(st.inner.iter().any(|l| l.learner.params() != start.params()));
    }

    /// `pretrain.optimizer`: per-task learners keep their Adam steps across epochs; fresh ones
    /// start every inner loop from zero moments.
    #[test]
    fn adam_moments_follow_pretrain_optimizer() {
        let all = |optimizer| PretrainConfig { tasks_per_epoch: 4, optimizer, ..Default::default() };
        // 2 iterations x 1 epoch x 2 minibatches per inner loop.
        let (st, _) = run(Method::Meta, all(OptimizerMode::PerTask), 3, 2);
        assert!(st.inner.iter().all(|l| l.learner.adam().step == 3 * 4), "every task's 3 loops");
        let (st, _) = run(Method::Meta, all(OptimizerMode::Fresh), 3, 2);
        assert!(st.inner.iter().all(|l| l.learner.adam().step == 4), "the last loop only");
    }

    /// DR trains one learner through every chosen task in turn, and theta is that learner.
    #[test]
    fn dr_trains_one_learner_on_the_chosen_tasks() {
        let (st, rows) = run(Method::Dr, PretrainConfig::default(), 2, 1);
        assert_eq!(st.inner.len(), 1);
        assert_eq!(st.inner[0].learner.iterations(), 2 * 3);
        assert_eq!(bytes(&st), st.inner[0].learner.to_bytes().unwrap());
        assert_eq!(rows.last().unwrap().updates, 2 * 3 * 2);
        assert_eq!(rows.last().unwrap().eval.n, 4 * 2, "two episodes of each training task");
    }
}
