//! The one batched rollout loop: many worlds of a [`BatchEnv`] stepped at once by a
//! [`BatchPolicy`], with auto-reset, handing every step to a [`BatchObserver`].
//!
//! This is the batched counterpart of [`crate::Rollout`]: on-policy learners (PPO) collect
//! their rollouts here, and evaluation of a batched policy runs the same loop. The loop owns
//! no logic of the episode itself: [`BatchEnv::step`] ends and resets every world at once when
//! the shared clock reaches the episode length, and the loop only accounts for it.
//!
//! Layouts are [`BatchEnv`]'s, feature-major: feature `f` of agent `i` in world `e` is
//! `obs[(i * obs_dim + f) * n_envs + e]`, and action component `c` (0 = x, 1 = y) of agent `i`
//! in world `e` is `actions[(2 * i + c) * n_envs + e]`.

use rand_chacha::ChaCha8Rng;

use crate::batch::BatchEnv;
use crate::policy::Policy;
use crate::rollout::Flow;
use crate::scenario::obs_dim;

/// A joint policy of every agent in every world of a batch.
pub trait BatchPolicy {
    /// Write the actions for the feature-major observations `obs` of `n_envs` worlds into
    /// `actions` (feature-major, two per agent per world; the env clips them to [-1, 1]).
    /// Randomness comes only from `rng`.
    fn act_batch(&mut self, obs: &[f32], n_envs: usize, actions: &mut [f32], rng: &mut ChaCha8Rng);
}

impl<P: BatchPolicy + ?Sized> BatchPolicy for &mut P {
    fn act_batch(&mut self, obs: &[f32], n_envs: usize, actions: &mut [f32], rng: &mut ChaCha8Rng) {
        (**self).act_batch(obs, n_envs, actions, rng)
    }
}

/// A single-world [`Policy`] applied to each world of a batch in turn (world 0 first), e.g. the
/// scripted controller as a reference on the same episodes a batched learner plays. Draws from
/// `rng` in world order, so it is as deterministic as its caller's seed.
#[derive(Debug, Clone)]
pub struct PerWorld<P> {
    /// The single-world policy.
    pub policy: P,
    obs: Vec<f32>,
    actions: Vec<f32>,
}

impl<P: Policy> PerWorld<P> {
    /// Wrap `policy`.
    pub fn new(policy: P) -> Self {
        PerWorld { policy, obs: Vec::new(), actions: Vec::new() }
    }
}

impl<P: Policy> BatchPolicy for PerWorld<P> {
    fn act_batch(&mut self, obs: &[f32], n_envs: usize, actions: &mut [f32], rng: &mut ChaCha8Rng) {
        let n = actions.len() / (2 * n_envs);
        let d = obs_dim(n);
        self.obs.resize(n * d, 0.0);
        self.actions.resize(2 * n, 0.0);
        for e in 0..n_envs {
            for (c, o) in self.obs.iter_mut().enumerate() {
                *o = obs[c * n_envs + e];
            }
            self.policy.act(&self.obs, &mut self.actions, rng);
            for (c, a) in self.actions.iter().enumerate() {
                actions[c * n_envs + e] = *a;
            }
        }
    }
}

/// What one batched step did, handed to the observer after the worlds stepped.
#[derive(Debug)]
pub struct BatchStep<'a> {
    /// Step number within the current episode of every world, 1-based (1..=episode_len).
    pub step: usize,
    /// Observations before the step (feature-major).
    pub obs: &'a [f32],
    /// Actions as the policy wrote them (before the env's clipping), feature-major.
    pub actions: &'a [f32],
    /// Rewards of this step: agent `i` of world `e` at `rewards[i * n_envs + e]`.
    pub rewards: &'a [f64],
    /// Observations after the step; when `done`, the first observations of the next episode.
    pub next_obs: &'a [f32],
    /// When `done` and the env keeps them ([`BatchEnv::keep_final_obs`]): the observations the
    /// episode ended with, which a learner bootstraps its truncated returns from.
    pub final_obs: Option<&'a [f32]>,
    /// True when this step ended the episode of every world (truncation; they were reset).
    pub done: bool,
}

/// Sees every step of the batched loop; it may change the policy between steps.
pub trait BatchObserver<P: ?Sized> {
    /// Called after every step.
    fn on_step(&mut self, _s: &BatchStep<'_>, _policy: &mut P) -> Flow {
        Flow::Continue
    }
}

/// The observer that looks at nothing.
impl<P: ?Sized> BatchObserver<P> for () {}

/// What one call of [`BatchRollout::run`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchStats {
    /// Batched steps taken (each steps every world once).
    pub steps: usize,
    /// Env steps: `steps * n_envs`.
    pub env_steps: u64,
    /// Team returns (all agents, all steps) of the episodes that ended during the call, one per
    /// world per finished episode, world order within an episode.
    pub episode_returns: Vec<f64>,
    /// True when an observer stopped the call early.
    pub stopped: bool,
}

/// Reusable buffers of the batched loop, and the team return each world has gathered in its
/// current episode (carried across calls, so a rollout may end mid-episode).
#[derive(Debug, Clone)]
pub struct BatchRollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
    running: Vec<f64>,
}

impl BatchRollout {
    /// Buffers for batches like `env`.
    pub fn new(env: &BatchEnv) -> Self {
        let ne = env.n_envs();
        BatchRollout {
            obs: vec![0.0; env.obs().len()],
            actions: vec![0.0; 2 * env.n_agents() * ne],
            running: vec![0.0; ne],
        }
    }

    /// Reset every world of `env` and forget the running returns: the start of a fresh set of
    /// episodes.
    pub fn reset(&mut self, env: &mut BatchEnv) {
        env.reset_all();
        self.running.fill(0.0);
    }

    /// Step `env` `steps` times with `policy` (drawing from `rng`), continuing from where the
    /// worlds are (call [`BatchRollout::reset`] first for fresh episodes), or until the
    /// observer says stop.
    pub fn run<P: BatchPolicy, O: BatchObserver<P>>(
        &mut self,
        env: &mut BatchEnv,
        steps: usize,
        policy: &mut P,
        observer: &mut O,
        rng: &mut ChaCha8Rng,
    ) -> BatchStats {
        let (n, ne) = (env.n_agents(), env.n_envs());
        assert_eq!(self.running.len(), ne, "a BatchRollout serves batches of one size");
        let mut stats = BatchStats::default();
        for _ in 0..steps {
            self.obs.copy_from_slice(env.obs());
            let step = env.t() + 1;
            policy.act_batch(&self.obs, ne, &mut self.actions, rng);
            let done = env.step(&self.actions);
            stats.steps += 1;
            stats.env_steps += ne as u64;
            let rewards = env.rewards();
            for i in 0..n {
                for (acc, r) in self.running.iter_mut().zip(&rewards[i * ne..(i + 1) * ne]) {
                    *acc += r;
                }
            }
            if done {
                stats.episode_returns.extend_from_slice(&self.running);
                self.running.fill(0.0);
            }
            let s = BatchStep {
                step,
                obs: &self.obs,
                actions: &self.actions,
                rewards,
                next_obs: env.obs(),
                final_obs: if done { env.final_obs() } else { None },
                done,
            };
            if observer.on_step(&s, policy) == Flow::Stop {
                stats.stopped = true;
                return stats;
            }
        }
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EnvConfig;
    use crate::policy::RandomPolicy;
    use crate::rollout::Rollout;
    use crate::scenario::ScenarioParams;
    use crate::task::Task;
    use crate::ScriptedPolicy;

    fn cfg(episode_len: usize) -> EnvConfig {
        EnvConfig { scenario: ScenarioParams { episode_len, ..Default::default() }, ..Default::default() }
    }

    /// The scripted controller through the batched loop plays, world by world, the episodes a
    /// single world plays from the same reset streams: same returns to the last bit.
    #[test]
    fn per_world_scripted_matches_single_world_episodes() {
        let (c, task) = (cfg(25), Task::from_index(3, 4).unwrap());
        let mut env = BatchEnv::new(&c, task, 3, 11).unwrap();
        let mut ro = BatchRollout::new(&env);
        ro.reset(&mut env);
        let mut pol = PerWorld::new(ScriptedPolicy::new(task, 1.0));
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let stats = ro.run(&mut env, 50, &mut pol, &mut (), &mut rng);
        assert_eq!((stats.steps, stats.env_steps, stats.episode_returns.len()), (50, 150, 6));
        let mut single = c.init(task).unwrap();
        let mut sro = Rollout::new(&single);
        let mut scripted = ScriptedPolicy::new(task, 1.0);
        for e in 0..3 {
            let mut env_rng = BatchEnv::env_rng(11, e);
            for ep in 0..2 {
                let s = sro.episode(&mut single, &mut scripted, &mut (), &mut env_rng, &mut rng);
                assert_eq!(s.team_return, stats.episode_returns[ep * 3 + e], "world {e}, episode {ep}");
            }
        }
    }

    struct Count {
        dones: Vec<usize>,
        finals: usize,
        rewards: f64,
    }
    impl<P> BatchObserver<P> for Count {
        fn on_step(&mut self, s: &BatchStep<'_>, _p: &mut P) -> Flow {
            if s.done {
                self.dones.push(s.step);
            }
            self.finals += s.final_obs.is_some() as usize;
            self.rewards += s.rewards.iter().sum::<f64>();
            if self.dones.len() == 2 {
                Flow::Stop
            } else {
                Flow::Continue
            }
        }
    }

    /// Episodes may straddle calls; returns are summed across them, the observer sees every
    /// reward the returns are made of, and a stop ends the call at once.
    #[test]
    fn running_returns_carry_across_calls_and_observer_stops() {
        let (c, task) = (cfg(4), Task::from_index(3, 1).unwrap());
        let mut env = BatchEnv::new(&c, task, 2, 5).unwrap();
        env.keep_final_obs(true);
        let mut ro = BatchRollout::new(&env);
        ro.reset(&mut env);
        let mut pol = PerWorld::new(RandomPolicy);
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let mut count = Count { dones: vec![], finals: 0, rewards: 0.0 };
        let a = ro.run(&mut env, 3, &mut pol, &mut count, &mut rng);
        assert!(a.episode_returns.is_empty());
        let b = ro.run(&mut env, 100, &mut pol, &mut count, &mut rng);
        assert!(b.stopped);
        assert_eq!(a.steps + b.steps, 8, "stopped after the second episode ended");
        assert_eq!(count.dones, vec![4, 4]);
        assert_eq!(count.finals, 2);
        let total: f64 = b.episode_returns.iter().sum();
        assert!((total - count.rewards).abs() < 1e-9, "{total} vs {}", count.rewards);
    }
}
