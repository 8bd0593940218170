//! The one episode loop. Training, evaluation, tracing and the Reptile inner loop all run
//! episodes through [`Rollout::episode`] and differ only in their policy and observer.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::Env;
use crate::params::MAX_AGENTS;
use crate::policy::Policy;
use crate::state::WorldState;

/// The reset stream and the policy stream of a rollout seeded `seed`: ChaCha8 streams 0 and 1
/// of it. `chrono rollout --seed` and the Python package's `reset(seed=...)` both start from
/// these, so the same seed gives the same episodes in both.
pub fn rollout_rngs(seed: u64) -> (ChaCha8Rng, ChaCha8Rng) {
    let mut env_rng = ChaCha8Rng::seed_from_u64(seed);
    env_rng.set_stream(0);
    let mut policy_rng = ChaCha8Rng::seed_from_u64(seed);
    policy_rng.set_stream(1);
    (env_rng, policy_rng)
}

/// What one step did, handed to the observer after the env stepped.
#[derive(Debug)]
pub struct Transition<'a> {
    /// Step number within the episode, 1-based (1..=episode_len).
    pub step: usize,
    /// Observations before the step (agent-major).
    pub obs: &'a [f32],
    /// Actions as applied (clipped to [-1, 1]), agent-major.
    pub actions: &'a [f64],
    /// Reward of every agent for this step.
    pub rewards: &'a [f64],
    /// Observations after the step.
    pub next_obs: &'a [f32],
    /// True on the last step (truncation).
    pub done: bool,
    /// State after the step.
    pub state: &'a WorldState,
}

/// Whether the loop goes on after an observer call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep stepping.
    Continue,
    /// End the episode now (a stop request, a numeric fault).
    Stop,
}

/// Sees every reset and step. It may change the policy between steps (a learner that updates
/// its weights mid-episode refreshes the actor it acts with).
pub trait Observer<P: ?Sized> {
    /// Called after the reset, with the initial state.
    fn on_reset(&mut self, _env: &Env) {}
    /// Called after every step.
    fn on_step(&mut self, _t: &Transition<'_>, _policy: &mut P) -> Flow {
        Flow::Continue
    }
}

/// The observer that looks at nothing.
impl<P: ?Sized> Observer<P> for () {}

/// Returns of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeStats {
    /// Sum of all agents' rewards over all steps (how openai/maddpg logs returns).
    pub team_return: f64,
    /// Each agent's return (first `n` entries).
    pub agent_returns: [f64; MAX_AGENTS],
    /// Number of agents.
    pub n: usize,
    /// Steps taken.
    pub steps: usize,
    /// True when an observer stopped the episode early.
    pub stopped: bool,
}

/// Reusable buffers for the episode loop (allocated once, reused for every episode).
#[derive(Debug, Clone)]
pub struct Rollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
}

impl Rollout {
    /// Buffers for worlds like `env`.
    pub fn new(env: &Env) -> Self {
        Rollout { obs: vec![0.0; env.obs().len()], actions: vec![0.0; 2 * env.n_agents()] }
    }

    /// Reset `env` from `env_rng`, then step it with `policy` (drawing from `policy_rng`) until
    /// truncation or until the observer says stop.
    pub fn episode<P: Policy, O: Observer<P>>(
        &mut self,
        env: &mut Env,
        policy: &mut P,
        observer: &mut O,
        env_rng: &mut ChaCha8Rng,
        policy_rng: &mut ChaCha8Rng,
    ) -> EpisodeStats {
        let n = env.n_agents();
        env.reset(env_rng);
        observer.on_reset(env);
        let mut stats =
            EpisodeStats { team_return: 0.0, agent_returns: [0.0; MAX_AGENTS], n, steps: 0, stopped: false };
        loop {
            self.obs.copy_from_slice(env.obs());
            policy.act_in(env, &self.obs, &mut self.actions, policy_rng);
            let done = env.step(&self.actions);
            stats.steps += 1;
            for (i, r) in env.rewards().iter().enumerate() {
                stats.agent_returns[i] += r;
                stats.team_return += r;
            }
            let t = Transition {
                step: env.t(),
                obs: &self.obs,
                actions: env.applied_actions(),
                rewards: env.rewards(),
                next_obs: env.obs(),
                done,
                state: env.state(),
            };
            if observer.on_step(&t, policy) == Flow::Stop {
                stats.stopped = !done;
                return stats;
            }
            if done {
                return stats;
            }
        }
    }
}
