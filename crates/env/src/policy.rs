//! The `Policy` trait every actor of the world implements (zero, random, scripted, learned,
//! planner).

use rand_chacha::ChaCha8Rng;

use crate::env::Env;

/// A joint policy: maps the observations of all agents to their actions.
///
/// `obs` is agent-major: agent `i`'s observation is `obs[i * obs_dim..(i + 1) * obs_dim]`
/// (`obs_dim = 5N + 2`). `actions` is agent-major too, two floats (x, y force in [-1, 1]) per
/// agent. Randomness comes only from `rng`, so a policy is as deterministic as its caller's seed.
pub trait Policy {
    /// Write the actions of all agents for the observations `obs` into `actions`.
    fn act(&mut self, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng);

    /// Act in `env` (before its step), whose observations are `obs`. What the rollout loop
    /// calls. A policy reads only the observations, as a learned actor does, so the default is
    /// [`Policy::act`]; the planner ([`crate::Planner`]), an oracle of the dynamics, reads the
    /// world's exact state and clock instead.
    fn act_in(&mut self, env: &Env, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        let _ = env;
        self.act(obs, actions, rng)
    }
}

/// Stand still: no force on any agent (the "standing still" reference).
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroPolicy;

impl Policy for ZeroPolicy {
    fn act(&mut self, _obs: &[f32], actions: &mut [f32], _rng: &mut ChaCha8Rng) {
        actions.fill(0.0);
    }
}

/// Each action component uniform in [-1, 1) from the policy's RNG (the "random" reference).
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomPolicy;

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        for a in actions.iter_mut() {
            *a = crate::scenario::uniform_pm1(rng) as f32;
        }
    }
}

impl<P: Policy + ?Sized> Policy for &mut P {
    fn act(&mut self, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        (**self).act(obs, actions, rng)
    }
    fn act_in(&mut self, env: &Env, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        (**self).act_in(env, obs, actions, rng)
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn act(&mut self, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        (**self).act(obs, actions, rng)
    }
    fn act_in(&mut self, env: &Env, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        (**self).act_in(env, obs, actions, rng)
    }
}
