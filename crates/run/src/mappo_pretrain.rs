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

use chrono_env::{EnvConfig, Task};
use chrono_meta::{
    meta_step, run_epochs, EpochLearner, EvalConfig, EvalRow, Form, InnerLoop, Method, OptimizerMode, PretrainConfig,
    Units,
};
use rand_chacha::ChaCha8Rng;

use crate::config::MappoPretrain;
use crate::error::{Error, Result};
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
/// are done or the reporter says stop: chrono-meta's [`run_epochs`] (the protocol every
/// learner pre-trains with) with PPO iterations in the inner loops.
pub fn pretrain_from(
    st: &mut MappoPretrainState,
    spec: &PretrainSpec<'_>,
    rep: &mut dyn Units<MappoPretrainState>,
) -> Result<EvalRow> {
    if st.worlds.len() != spec.tasks.len() {
        return Err(fault!(
            "a pre-training on {} tasks has as many sets of worlds as tasks; this state has {}",
            spec.tasks.len(),
            st.worlds.len()
        ));
    }
    run_epochs(&mut Epochs { st, spec }, spec.method, spec.pretrain, spec.eval, rep)
}

/// MAPPO's side of pre-training: an inner loop is `mappo-pretrain.iterations` PPO iterations
/// of a task's learner on that task's worlds; every parameter (the actor, its log-stds and the
/// value) is a meta parameter; both learning rates follow the epochs (`mappo.anneal-lr`).
struct Epochs<'a, 's> {
    st: &'a mut MappoPretrainState,
    spec: &'a PretrainSpec<'s>,
}

/// One MAPPO inner loop: a task's learner with its streams, on that task's worlds.
struct Iterations<'a> {
    one: &'a mut InnerLearner,
    worlds: &'a mut TaskWorlds,
    iterations: u64,
}

impl InnerLoop for Iterations<'_> {
    type Error = Error;
    fn run(&mut self) -> Result<u64> {
        iterate(self.one, self.worlds, self.iterations)
    }
}

impl Epochs<'_, '_> {
    /// Both learning rates' factor in `epoch`.
    fn lr_scale(&self, epoch: u64) -> f64 {
        self.st.theta.config().lr_scale(epoch, self.spec.pretrain.epochs)
    }
}

impl EpochLearner for Epochs<'_, '_> {
    type Error = Error;
    type State = MappoPretrainState;
    type Inner<'b>
        = Iterations<'b>
    where
        Self: 'b;

    fn n_tasks(&self) -> usize {
        self.spec.tasks.len()
    }
    fn n_learners(&self) -> usize {
        self.st.inner.len()
    }
    fn done(&self) -> u64 {
        self.st.done
    }
    fn set_done(&mut self, epochs: u64) {
        self.st.done = epochs;
    }
    fn env_steps(&self) -> u64 {
        self.st.env_steps
    }
    fn add_env_steps(&mut self, steps: u64) {
        self.st.env_steps += steps;
    }
    fn wall_s(&self) -> f64 {
        self.st.wall_s
    }
    fn set_wall_s(&mut self, secs: f64) {
        self.st.wall_s = secs;
    }
    fn task_stream(&mut self) -> &mut ChaCha8Rng {
        &mut self.st.tasks
    }
    fn state(&self) -> &MappoPretrainState {
        self.st
    }

    fn row(&mut self, wall_s: f64) -> Result<EvalRow> {
        let spec = self.spec;
        let mut actor = self.st.theta.actor(true)?;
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
            episodes: self.st.done,
            env_steps: self.st.env_steps,
            updates: self.st.updates(),
            wall_s,
            eval: chrono_meta::stats::try_summarize(&returns)?,
        })
    }

    fn dr_epoch(&mut self, chosen: &[usize], epoch: u64) -> Result<u64> {
        let scale = self.lr_scale(epoch);
        let MappoPretrainState { theta, inner, worlds, .. } = &mut *self.st;
        let one = &mut inner[0];
        one.learner.set_lr_scale(scale);
        let mut steps = 0;
        for &t in chosen {
            steps += iterate(one, &mut worlds[t], self.spec.inner.iterations)?;
        }
        *theta = one.learner.clone();
        Ok(steps)
    }

    fn start_inner(&mut self, t: usize, epoch: u64) -> Result<()> {
        let scale = self.lr_scale(epoch);
        let MappoPretrainState { theta, inner, .. } = &mut *self.st;
        let l = &mut inner[t].learner;
        l.params_mut().copy_from_slice(theta.params());
        if self.spec.pretrain.optimizer == OptimizerMode::Fresh {
            l.reset_optimizer();
        }
        l.set_lr_scale(scale);
        Ok(())
    }

    fn inner_loops(&mut self, chosen: &[usize]) -> Vec<Iterations<'_>> {
        let iterations = self.spec.inner.iterations;
        self.st
            .inner
            .iter_mut()
            .zip(self.st.worlds.iter_mut())
            .enumerate()
            .filter(|(t, _)| chosen.contains(t))
            .map(|(_, (one, worlds))| Iterations { one, worlds, iterations })
            .collect()
    }

    fn meta_step(&mut self, chosen: &[usize], eps: f64, form: Form) {
        let MappoPretrainState { theta, inner, .. } = &mut *self.st;
        let phis: Vec<&[f32]> = chosen.iter().map(|&t| inner[t].learner.params()).collect();
        meta_step(theta.params_mut(), &phis, eps, form);
    }

    fn theta(&self) -> &[f32] {
        self.st.theta.params()
    }
    fn weight_name(&self, k: usize) -> String {
        chrono_meta::learner::weight_name(self.st.theta.layout(), k)
    }
}

/// `k` PPO iterations of `one` on `w`; the env steps they took.
fn iterate(one: &mut InnerLearner, w: &mut TaskWorlds, k: u64) -> Result<u64> {
    let mut steps = 0;
    for _ in 0..k {
        steps += one.learner.iterate(&mut w.env, &mut w.rollout, &mut one.policy, &mut one.minibatch)?.env_steps;
    }
    Ok(steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use chrono_env::{EnvConfig, Flow};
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
