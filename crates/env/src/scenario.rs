//! The chronological scenario (paper sections 3.1, 3.2, 4.1): reset, observation and reward.

use rand::RngCore;

use crate::error::EnvError;
use crate::order_context::OrderContext;
use crate::params::{sqrt_lt_threshold, WorldParams, MAX_AGENTS};
use crate::state::WorldState;
use crate::task::{check_agents, Task};

/// Default number of agents (paper section 4.1: "the three agents in our scenario").
pub const DEFAULT_AGENTS: usize = 3;
/// Default order-penalty coefficient beta (paper eq. 5 and section 4.3).
pub const DEFAULT_BETA: f64 = 1.0;
/// Default and smallest landmark separation, m: two agent radii, so that agents sitting on
/// their landmarks never have to overlap (paper 3.1 "excluded generated positions where any two
/// landmarks are too close").
pub const MIN_LANDMARK_SEPARATION: f64 = 0.3;
/// Largest landmark separation accepted, m. Landmarks are re-drawn jointly until every pair is
/// far enough apart; at 0.5 and 8 agents that takes a few hundred draws on average, beyond it
/// resets would become slow for large teams.
pub const MAX_LANDMARK_SEPARATION: f64 = 0.5;
/// Episode length in steps (paper 4.3: "train the models for an episode (25 steps)").
pub const EPISODE_LEN: usize = 25;
/// Half-width of the square in which agents and landmarks are reset, m (paper 4.1: 2 x 2).
pub const ARENA_HALF_WIDTH: f64 = 1.0;

/// Length of one agent's observation for `n` agents: 2 + 2 + 2n + 2(n-1) + n = 5n + 2.
pub const fn obs_dim(n: usize) -> usize {
    5 * n + 2
}

/// Index of an agent's own velocity (x, then y) in its observation ([`observe_with`]).
pub const VELOCITY_OBS: usize = 0;

/// Index of agent `i`'s own landmark, relative to the agent (x, then y), in its observation
/// ([`observe_with`]: velocity, position, then every landmark in agent order).
pub const fn own_landmark_obs(i: usize) -> usize {
    4 + 2 * i
}

/// What defines a scenario apart from its task: team size, beta, landmark separation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioParams {
    /// Number of agents (= landmarks), 2..=8.
    pub n_agents: usize,
    /// Coefficient of the order penalty, >= 0.
    pub beta: f64,
    /// Minimum distance between any two landmarks at reset, m, in [0.3, 0.5].
    pub min_landmark_separation: f64,
    /// Steps per episode (truncation), >= 1.
    pub episode_len: usize,
    /// What the observation says about the order (task inference, crate::context). Default none: the
    /// paper's observation.
    pub context: OrderContext,
    /// Append the direction to the agent's own landmark, `r / (|r| + GOAL_DIRECTION_SCALE)`, to
    /// its observation (after the context's features): a feature that changes sign sharply at
    /// the landmark, so an actor can come to rest on it precisely. Default false: the
    /// paper's observation.
    pub goal_direction: bool,
}

/// Softening of the goal-direction feature, m: below this distance it is linear in the offset
/// (slope 1 / 0.01 m), above it a unit vector. A tenth of the 5 cm a MADDPG actor was measured
/// to rest short of its landmark (docs/experiments/what-limits-meta-at-beta-1.md, "What the gap to the scripted
/// controller is made of").
pub const GOAL_DIRECTION_SCALE: f64 = 0.01;

/// Extra observation floats per agent with `goal_direction`: the softened direction's x and y.
pub const GOAL_DIRECTION_FEATURES: usize = 2;

impl Default for ScenarioParams {
    fn default() -> Self {
        ScenarioParams {
            n_agents: DEFAULT_AGENTS,
            beta: DEFAULT_BETA,
            min_landmark_separation: MIN_LANDMARK_SEPARATION,
            episode_len: EPISODE_LEN,
            context: OrderContext::None,
            goal_direction: false,
        }
    }
}

impl ScenarioParams {
    /// Length of one agent's observation: [`obs_dim`] plus the context's and the goal direction's features.
    pub const fn obs_dim(&self) -> usize {
        obs_dim(self.n_agents) + self.context.features() + if self.goal_direction { GOAL_DIRECTION_FEATURES } else { 0 }
    }

    /// Check every value; the error names the parameter.
    pub fn validate(&self) -> Result<(), EnvError> {
        check_agents("agents", self.n_agents)?;
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(EnvError::range("beta", self.beta, "must be a finite number >= 0"));
        }
        let s = self.min_landmark_separation;
        if !(MIN_LANDMARK_SEPARATION..=MAX_LANDMARK_SEPARATION).contains(&s) {
            return Err(EnvError::range(
                "min-landmark-separation",
                s,
                format!("must be between {MIN_LANDMARK_SEPARATION} and {MAX_LANDMARK_SEPARATION}"),
            ));
        }
        if self.episode_len == 0 {
            return Err(EnvError::range("episode-len", 0, "must be at least 1"));
        }
        Ok(())
    }
}

/// A uniform draw in [-1, 1) from the top 53 bits of one `u64` (spelled out rather than taken
/// from `rand`'s float conversion, so that a rand upgrade cannot change chrono's episodes).
#[inline]
pub fn uniform_pm1(rng: &mut impl RngCore) -> f64 {
    const SCALE: f64 = 2.0 / (1u64 << 53) as f64;
    (rng.next_u64() >> 11) as f64 * SCALE - 1.0
}

/// Reset: agents then landmarks uniform in the arena (x then y for each entity), velocities zero;
/// all landmarks are re-drawn until every pair is at least `min_landmark_separation` apart.
pub fn reset(sp: &ScenarioParams, s: &mut WorldState, rng: &mut impl RngCore) {
    let n = sp.n_agents;
    *s = WorldState::zeros(n);
    for i in 0..n {
        s.px[i] = ARENA_HALF_WIDTH * uniform_pm1(rng);
        s.py[i] = ARENA_HALF_WIDTH * uniform_pm1(rng);
    }
    let sep = sp.min_landmark_separation;
    loop {
        for k in 0..n {
            s.lx[k] = ARENA_HALF_WIDTH * uniform_pm1(rng);
            s.ly[k] = ARENA_HALF_WIDTH * uniform_pm1(rng);
        }
        if landmarks_separated(s, sep) {
            return;
        }
    }
}

/// True when every pair of landmarks is at least `sep` apart.
pub fn landmarks_separated(s: &WorldState, sep: f64) -> bool {
    for a in 0..s.n {
        for b in (a + 1)..s.n {
            let dx = s.lx[a] - s.lx[b];
            let dy = s.ly[a] - s.ly[b];
            if (dx * dx + dy * dy).sqrt() < sep {
                return false;
            }
        }
    }
    true
}

/// Which landmarks are occupied: some agent's centre strictly within `occupied_radius`.
#[inline]
pub fn occupancy(p: &WorldParams, s: &WorldState) -> [bool; MAX_AGENTS] {
    let mut occ = [false; MAX_AGENTS];
    let r2 = sqrt_lt_threshold(p.occupied_radius);
    for (k, o) in occ.iter_mut().enumerate().take(s.n) {
        for i in 0..s.n {
            let dx = s.px[i] - s.lx[k];
            let dy = s.py[i] - s.ly[k];
            if dx * dx + dy * dy < r2 {
                *o = true;
                break;
            }
        }
    }
    occ
}

/// Write every agent's observation (agent-major, `obs_dim(n)` floats each) into `obs`:
/// own velocity, own position, each landmark relative to the agent, each other agent relative
/// to the agent (agent order, skipping itself), then one 0/1 occupied flag per landmark.
#[inline]
pub fn observe(p: &WorldParams, s: &WorldState, obs: &mut [f32]) {
    let occ = occupancy(p, s);
    let mut flags = [0.0f32; MAX_AGENTS];
    for (f, o) in flags.iter_mut().zip(occ) {
        *f = if o { 1.0 } else { 0.0 };
    }
    observe_with(s, &flags, obs);
}

/// [`observe`] with the occupied flags (0/1, one per landmark) already computed.
#[inline]
pub fn observe_with(s: &WorldState, occupied: &[f32; MAX_AGENTS], obs: &mut [f32]) {
    let n = s.n;
    // The stride may exceed `obs_dim(n)` (a context's features follow, written by the env).
    let stride = obs.len() / n;
    for (i, o) in obs.chunks_exact_mut(stride).enumerate().take(n) {
        let o = &mut o[..obs_dim(n)];
        let (x, y) = (s.px[i], s.py[i]);
        o[0] = s.vx[i] as f32;
        o[1] = s.vy[i] as f32;
        o[2] = x as f32;
        o[3] = y as f32;
        let (rel_landmarks, rest) = o[4..].split_at_mut(2 * n);
        for (k, r) in rel_landmarks.chunks_exact_mut(2).enumerate() {
            r[0] = (s.lx[k] - x) as f32;
            r[1] = (s.ly[k] - y) as f32;
        }
        let (rel_agents, flags) = rest.split_at_mut(2 * (n - 1));
        for (r, j) in rel_agents.chunks_exact_mut(2).zip((0..n).filter(|&j| j != i)) {
            r[0] = (s.px[j] - x) as f32;
            r[1] = (s.py[j] - y) as f32;
        }
        flags.copy_from_slice(&occupied[..n]);
    }
}

/// The paper's reward (eq. 2-5) on the post-step state, for every agent:
/// `R_i = -d_i - c_i - beta * max(0, d_p - d_i)`, `d_i` the distance to its landmark, `c_i` the
/// number of other agents overlapping it (strictly closer than the sum of radii), `p` its
/// precedent in `task` (no order term for the first agent of the order).
#[inline]
pub fn reward(p: &WorldParams, s: &WorldState, task: &Task, beta: f64, rewards: &mut [f64]) {
    reward_from(&distances(s), &collisions(p, s), task, beta, rewards);
}

/// [`reward`] from the distances and collision counts already computed (the env shares them
/// with the order inference instead of computing them twice).
#[inline]
pub fn reward_from(d: &[f64; MAX_AGENTS], collisions: &[u32; MAX_AGENTS], task: &Task, beta: f64, rewards: &mut [f64]) {
    for (i, r) in rewards.iter_mut().enumerate() {
        let order = match task.precedent(i) {
            Some(j) => beta * (d[j] - d[i]).max(0.0),
            None => 0.0,
        };
        *r = -d[i] - collisions[i] as f64 - order;
    }
}

/// Every agent's distance to its own landmark, `d_i` of [`reward`].
#[inline]
pub fn distances(s: &WorldState) -> [f64; MAX_AGENTS] {
    let mut d = [0.0; MAX_AGENTS];
    for (i, di) in d.iter_mut().enumerate().take(s.n) {
        *di = s.dist_to_landmark(i);
    }
    d
}

/// Every agent's collision count: the other agents overlapping it (centres strictly closer than
/// the sum of radii), the `c_i` of [`reward`].
#[inline]
pub fn collisions(p: &WorldParams, s: &WorldState) -> [u32; MAX_AGENTS] {
    collisions_at_radius(p.agent_radius, s)
}

/// [`collisions`] for agents of radius `agent_radius` (m): the one collision test, which the
/// renderer's marks use too. The batched world keeps its own struct-of-arrays form of it, tested
/// equal to this one (`batch::tests::collisions_equal_the_single_world_test_near_the_boundary`).
#[inline]
pub fn collisions_at_radius(agent_radius: f64, s: &WorldState) -> [u32; MAX_AGENTS] {
    let n = s.n;
    let mut collisions = [0u32; MAX_AGENTS];
    let touch2 = sqrt_lt_threshold(agent_radius + agent_radius);
    for a in 0..n {
        for b in (a + 1)..n {
            let dx = s.px[a] - s.px[b];
            let dy = s.py[a] - s.py[b];
            if dx * dx + dy * dy < touch2 {
                collisions[a] += 1;
                collisions[b] += 1;
            }
        }
    }
    collisions
}
