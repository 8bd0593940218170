//! The `Policy` trait every actor of the world implements (zero, random, scripted, learned).

use rand_chacha::ChaCha8Rng;

/// A joint policy: maps the observations of all agents to their actions.
///
/// `obs` is agent-major: agent `i`'s observation is `obs[i * obs_dim..(i + 1) * obs_dim]`
/// (`obs_dim = 5N + 2`). `actions` is agent-major too, two floats (x, y force in [-1, 1]) per
/// agent. Randomness comes only from `rng`, so a policy is as deterministic as its caller's seed.
pub trait Policy {
    /// Write the actions of all agents for the observations `obs` into `actions`.
    fn act(&mut self, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng);
}
