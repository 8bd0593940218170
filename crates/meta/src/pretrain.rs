//! Pre-training on the training tasks: Reptile-MADDPG (META, paper Algorithm 1) and the domain
//! randomization baseline (DR). Both run the same epochs (k tasks drawn without replacement, one
//! exploring episode of each), the same update schedule and the same evaluation; they differ
//! only in what happens between tasks: DR keeps training one learner, META starts every task's
//! inner loop from theta and moves theta towards the results (eq. 11).

use chrono_env::{Env, Rollout, Task};
use chrono_maddpg::Maddpg;

use crate::error::{Error, Result};
use crate::evaluate::{evaluate, EvalConfig};
use crate::learner::Learner;
use crate::protocol::{run_epochs, EpochLearner, InnerLoop, Method, OptimizerMode, PretrainConfig, TargetMode};
use crate::reporter::{EvalRow, Units};
use crate::reptile::{meta_step, Form};
use crate::state::{Pretraining, Shape, Slot, TrainState};
use crate::streams::{stream, Rngs, Stream};

/// What errors call this protocol.
const PROTOCOL: &str = "pre-training";

/// The result of pre-training: the parameters to fine-tune from, and the last evaluation.
pub struct Pretrained {
    /// theta (META) or the DR learner's networks.
    pub maddpg: Maddpg,
    /// The last evaluation row.
    pub last: EvalRow,
}

/// Pre-train with `method` from `learner` (fresh weights, empty replay) on `tasks`. (A wrapper
/// of [`pretrain_from`] from a fresh [`TrainState::pretrain`].)
#[allow(clippy::too_many_arguments)]
pub fn pretrain(
    method: Method,
    learner: Learner,
    env: &Env,
    tasks: &[Task],
    cfg: &PretrainConfig,
    eval: &EvalConfig,
    seed: u64,
    reporter: &mut dyn Units<TrainState>,
) -> Result<Pretrained> {
    let mut state = TrainState::pretrain(method, learner, tasks.len(), seed);
    let last = pretrain_from(method, &mut state, env, tasks, cfg, eval, reporter)?;
    match state.shape {
        Shape::Pretraining(p) => Ok(Pretrained { maddpg: p.theta, last }),
        Shape::SingleTask(_) => Err(Error::Report(format!("{PROTOCOL} ended with a single-task state"))),
    }
}

/// Continue pre-training from `state` (fresh from [`TrainState::pretrain`], or loaded) until
/// `cfg.epochs` epochs are done or the reporter says stop ([`TrainState::trained`] is the
/// result): the protocol's [`run_epochs`] with MADDPG's episodes in the inner loops. The
/// reporter gets what [`crate::train_from`] gives it, per epoch.
#[allow(clippy::too_many_arguments)]
pub fn pretrain_from(
    method: Method,
    state: &mut TrainState,
    env: &Env,
    tasks: &[Task],
    cfg: &PretrainConfig,
    eval: &EvalConfig,
    reporter: &mut dyn Units<TrainState>,
) -> Result<EvalRow> {
    state.pretraining(PROTOCOL)?;
    // Per learner: its env and rollout buffers (rebuilt: an env is reset every episode). The
    // learners (replay buffer, and per the config targets and Adam state) and their streams
    // live in the state. DR uses only the first.
    let n_slots = state.slots().len();
    let mut epochs = Epochs {
        state,
        eval_env: env.clone(),
        envs: (0..n_slots).map(|_| env.clone()).collect(),
        rollouts: (0..n_slots).map(|_| Rollout::new(env)).collect(),
        tasks,
        cfg,
        eval,
    };
    run_epochs(&mut epochs, method, cfg, eval, reporter)
}

/// MADDPG's side of pre-training: an inner loop is `pretrain.inner-episodes` exploring episodes
/// of one world with their updates; theta holds the online weights and, with
/// `pretrain.targets = "reptile"`, the targets as meta parameters.
struct Epochs<'a> {
    state: &'a mut TrainState,
    eval_env: Env,
    envs: Vec<Env>,
    rollouts: Vec<Rollout>,
    tasks: &'a [Task],
    cfg: &'a PretrainConfig,
    eval: &'a EvalConfig,
}

impl Epochs<'_> {
    fn parts(&mut self) -> Result<&mut Pretraining> {
        self.state.pretraining(PROTOCOL)
    }
}

/// One MADDPG inner loop: a task's learner, its world and its rollout buffers.
struct Episodes<'a> {
    slot: &'a mut Slot,
    env: &'a mut Env,
    rollout: &'a mut Rollout,
    episodes: u64,
}

impl InnerLoop for Episodes<'_> {
    type Error = Error;
    fn run(&mut self) -> Result<u64> {
        let before = self.slot.learner.env_steps;
        for _ in 0..self.episodes {
            self.slot.learner.train_episode(self.env, self.rollout, &mut self.slot.rngs)?;
        }
        Ok(self.slot.learner.env_steps - before)
    }
}

impl EpochLearner for Epochs<'_> {
    type Error = Error;
    type State = TrainState;
    type Inner<'b>
        = Episodes<'b>
    where
        Self: 'b;

    fn n_tasks(&self) -> usize {
        self.tasks.len()
    }
    fn n_learners(&self) -> usize {
        self.state.slots().len()
    }
    fn done(&self) -> u64 {
        self.state.done
    }
    fn set_done(&mut self, epochs: u64) {
        self.state.done = epochs;
    }
    fn env_steps(&self) -> u64 {
        self.state.env_steps()
    }
    /// The learners count their own env steps.
    fn add_env_steps(&mut self, _steps: u64) {}
    fn wall_s(&self) -> f64 {
        self.state.wall_s
    }
    fn set_wall_s(&mut self, secs: f64) {
        self.state.wall_s = secs;
    }
    fn task_stream(&mut self) -> &mut rand_chacha::ChaCha8Rng {
        &mut self.state.tasks
    }
    fn state(&self) -> &TrainState {
        self.state
    }

    fn row(&mut self, wall_s: f64) -> Result<EvalRow> {
        let mut policy = self.state.trained().actor_snapshot();
        policy.set_noise_std(0.0);
        let s = evaluate(&mut self.eval_env, self.tasks, &mut policy, self.eval)?;
        Ok(EvalRow {
            episodes: self.state.done,
            env_steps: self.state.env_steps(),
            updates: self.state.slots().iter().map(|s| s.learner.maddpg.updates()).sum(),
            wall_s,
            eval: s,
        })
    }

    fn dr_epoch(&mut self, chosen: &[usize], _epoch: u64) -> Result<u64> {
        let (tasks, episodes) = (self.tasks, self.cfg.inner_episodes);
        let Pretraining { slots, theta } = self.state.pretraining(PROTOCOL)?;
        let slot = &mut slots[0];
        let before = slot.learner.env_steps;
        for &t in chosen {
            self.envs[0].set_task(tasks[t])?;
            for _ in 0..episodes {
                slot.learner.train_episode(&mut self.envs[0], &mut self.rollouts[0], &mut slot.rngs)?;
            }
        }
        *theta = slot.learner.maddpg.clone();
        Ok(slot.learner.env_steps - before)
    }

    fn start_inner(&mut self, t: usize, _epoch: u64) -> Result<()> {
        let (targets, optimizer, task) = (self.cfg.targets, self.cfg.optimizer, self.tasks[t]);
        let Pretraining { slots, theta } = self.parts()?;
        let s = &mut slots[t];
        s.learner.maddpg.set_params(theta.params())?;
        if targets == TargetMode::Reptile {
            s.learner.maddpg.target_params_mut().copy_from_slice(theta.target_params());
        }
        if optimizer == OptimizerMode::Fresh {
            s.learner.maddpg.reset_optimizer();
        }
        s.learner.maddpg.write_actor_snapshot(&mut s.learner.policy)?;
        self.envs[t].set_task(task)?;
        Ok(())
    }

    fn inner_loops(&mut self, chosen: &[usize]) -> Vec<Episodes<'_>> {
        let episodes = self.cfg.inner_episodes;
        let Shape::Pretraining(Pretraining { slots, .. }) = &mut self.state.shape else {
            // `pretrain_from` checked the shape; training does not change it.
            return Vec::new();
        };
        slots
            .iter_mut()
            .zip(self.envs.iter_mut())
            .zip(self.rollouts.iter_mut())
            .enumerate()
            .filter(|(i, _)| chosen.contains(i))
            .map(|(_, ((slot, env), rollout))| Episodes { slot, env, rollout, episodes })
            .collect()
    }

    fn meta_step(&mut self, chosen: &[usize], eps: f64, form: Form) {
        let targets = self.cfg.targets;
        let Shape::Pretraining(Pretraining { slots, theta }) = &mut self.state.shape else {
            return;
        };
        let phis: Vec<&[f32]> = chosen.iter().map(|&t| slots[t].learner.maddpg.params()).collect();
        meta_step(theta.params_mut(), &phis, eps, form);
        if targets == TargetMode::Reptile {
            let phis: Vec<&[f32]> = chosen.iter().map(|&t| slots[t].learner.maddpg.target_params()).collect();
            meta_step(theta.target_params_mut(), &phis, eps, form);
        }
    }

    fn theta(&self) -> &[f32] {
        self.state.trained().params()
    }
    fn weight_name(&self, k: usize) -> String {
        crate::learner::weight_name(self.state.trained().layout(), k)
    }
}

impl TrainState {
    /// The start of pre-training from `learner` (fresh weights, empty replay) on `n_tasks`
    /// training tasks: META has one slot per task (its replay buffer, targets and Adam state
    /// persist across epochs), DR one.
    pub fn pretrain(method: Method, learner: Learner, n_tasks: usize, seed: u64) -> Self {
        let n_slots = if method == Method::Meta { n_tasks } else { 1 };
        let slots =
            (0..n_slots).map(|t| Slot { learner: learner.clone(), rngs: Rngs::new(seed, 1 + t as u64) }).collect();
        TrainState {
            done: 0,
            tasks: stream(seed, Stream::Tasks, 0),
            wall_s: 0.0,
            shape: Shape::Pretraining(Pretraining { slots, theta: learner.maddpg }),
        }
    }
}
