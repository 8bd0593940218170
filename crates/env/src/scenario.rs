//! The chronological scenario (paper sections 3.1, 3.2, 4.1): reset, observation and reward.

use rand::RngCore;

use crate::error::EnvError;
use crate::order_context::OrderContext;
use crate::params::{sqrt_lt_threshold, WorldParams, MAX_AGENTS};
use crate::state::{row, row_mut, WorldState};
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

/// Index of an agent's own velocity (x, then y) in its observation ([`observe_worlds`]).
pub const VELOCITY_OBS: usize = 0;

/// Index of agent `i`'s own landmark, relative to the agent (x, then y), in its observation
/// ([`observe_worlds`]: velocity, position, then every landmark in agent order).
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
/// to rest short of its landmark (docs/experiments/what-limits-meta-at-beta-1.md, "What the gap
/// is made of").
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

/// The positions of `ne` worlds of `n` agents, world-major (agent `i` of world `e` at `i ne + e`),
/// as the stages of the reward and the observation read them: a batched world's arrays, or
/// (`ne = 1`) one [`WorldState`]'s.
#[derive(Debug, Clone, Copy)]
pub struct Positions<'a> {
    /// Agents.
    pub n: usize,
    /// Worlds.
    pub ne: usize,
    /// Agent x positions.
    pub px: &'a [f64],
    /// Agent y positions.
    pub py: &'a [f64],
    /// Landmark x positions (landmark `k` of world `e` at `k ne + e`).
    pub lx: &'a [f64],
    /// Landmark y positions.
    pub ly: &'a [f64],
}

impl<'a> Positions<'a> {
    /// One world's positions.
    #[inline(always)]
    pub fn of(s: &'a WorldState) -> Self {
        Self::of_team(s, s.n)
    }

    /// One world's positions, its team size `n = s.n` given (the single world's step passes it
    /// as a constant, so that the stages are compiled for its team size).
    #[inline(always)]
    pub fn of_team(s: &'a WorldState, n: usize) -> Self {
        Positions { n, ne: 1, px: &s.px[..n], py: &s.py[..n], lx: &s.lx[..n], ly: &s.ly[..n] }
    }
}

/// The order term of the paper's reward (eq. 5), `beta * max(0, d_p - d_i)`: how much closer to
/// its landmark agent `i` is than its precedent `p` is to its own (`d_p = None`: `i` is first in
/// the order, no term). The one place the order penalty is written: the reward, the order
/// inference and the renderer's marks read it.
#[inline(always)]
pub fn order_penalty(d_i: f64, d_p: Option<f64>, beta: f64) -> f64 {
    match d_p {
        Some(d_p) => beta * (d_p - d_i).max(0.0),
        None => 0.0,
    }
}

/// The paper's reward of one agent (eq. 2-5): `-d_i - c_i - beta max(0, d_p - d_i)`, from its
/// distance to its landmark, its collision count and its precedent's distance
/// ([`order_penalty`]). The one place the reward is written: every world, single or batched,
/// computes its rewards with it.
#[inline(always)]
pub fn agent_reward(d_i: f64, collisions: f64, d_p: Option<f64>, beta: f64) -> f64 {
    -d_i - collisions - order_penalty(d_i, d_p, beta)
}

/// Every agent's distance to its own landmark in every world (`d_i` of the reward) into `dist`.
#[inline(always)]
pub fn distances_worlds(w: &Positions<'_>, dist: &mut [f64]) {
    let len = dist.len();
    let (px, py, lx, ly) = (&w.px[..len], &w.py[..len], &w.lx[..len], &w.ly[..len]);
    for k in 0..len {
        let dx = px[k] - lx[k];
        let dy = py[k] - ly[k];
        dist[k] = (dx * dx + dy * dy).sqrt();
    }
}

/// Every agent's collision count in every world (`c_i` of the reward: the other agents whose
/// squared centre distance is below `touch2`, [`crate::params::SquaredThresholds`]: strictly
/// closer than two radii) into `hits`, as floats. The one collision test: the reward, the order
/// inference and the renderer's marks use it.
#[inline(always)]
pub fn collisions_worlds(touch2: f64, w: &Positions<'_>, hits: &mut [f64]) {
    let (n, ne) = (w.n, w.ne);
    for i in 0..n {
        row_mut(hits, i, ne).fill(0.0);
    }
    for a in 0..n {
        for b in (a + 1)..n {
            let (lo, hi) = hits.split_at_mut(b * ne);
            let (ha, hb) = (row_mut(lo, a, ne), row_mut(hi, 0, ne));
            let (xa, ya, xb, yb) = (row(w.px, a, ne), row(w.py, a, ne), row(w.px, b, ne), row(w.py, b, ne));
            for e in 0..ne {
                let dx = xa[e] - xb[e];
                let dy = ya[e] - yb[e];
                let hit = if dx * dx + dy * dy < touch2 { 1.0 } else { 0.0 };
                ha[e] += hit;
                hb[e] += hit;
            }
        }
    }
}

/// The reward of every agent of every world ([`agent_reward`]) from the distances and the
/// collision counts, into `rewards` (`i ne + e`).
#[inline(always)]
pub fn reward_worlds(n: usize, ne: usize, task: &Task, beta: f64, dist: &[f64], hits: &[f64], rewards: &mut [f64]) {
    for i in 0..n {
        let (di, hi, rew) = (row(dist, i, ne), row(hits, i, ne), row_mut(rewards, i, ne));
        match task.precedent(i) {
            Some(j) => {
                let dj = row(dist, j, ne);
                for e in 0..ne {
                    rew[e] = agent_reward(di[e], hi[e], Some(dj[e]), beta);
                }
            }
            None => {
                for e in 0..ne {
                    rew[e] = agent_reward(di[e], hi[e], None, beta);
                }
            }
        }
    }
}

/// The occupied flag (0/1) of every landmark of every world into `occ` (`k ne + e`): some
/// agent's squared centre distance below `r2` ([`crate::params::SquaredThresholds`]: strictly
/// within the occupied radius).
#[inline(always)]
pub fn occupancy_worlds(r2: f64, w: &Positions<'_>, occ: &mut [f32]) {
    let ne = w.ne;
    for ((occ, lx), ly) in occ.chunks_exact_mut(ne).zip(w.lx.chunks_exact(ne)).zip(w.ly.chunks_exact(ne)) {
        occ.fill(0.0);
        for (px, py) in w.px.chunks_exact(ne).zip(w.py.chunks_exact(ne)) {
            for ((((o, px), py), lx), ly) in occ.iter_mut().zip(px).zip(py).zip(lx).zip(ly) {
                let dx = px - lx;
                let dy = py - ly;
                *o = if dx * dx + dy * dy < r2 { 1.0 } else { *o };
            }
        }
    }
}

/// Every agent's observation in every world, feature-major: feature `f` of agent `i` in world
/// `e` at `obs[(i stride + f) ne + e]` (with `ne = 1`, agent-major). Own velocity, own position,
/// each landmark relative to the agent, each other agent relative to the agent (agent order,
/// skipping itself), then one occupied flag per landmark: the first [`obs_dim`]`(n)` of the
/// agent's `stride` features (an observation option's features follow, crate::context).
#[inline(always)]
pub fn observe_worlds(w: &Positions<'_>, (vx, vy): (&[f64], &[f64]), occ: &[f32], stride: usize, obs: &mut [f32]) {
    let (n, ne) = (w.n, w.ne);
    let rel = |out: &mut [f32], other: &[f64], me: &[f64]| {
        for ((o, a), b) in out.iter_mut().zip(other).zip(me) {
            *o = (a - b) as f32;
        }
    };
    let agents = || w.px.chunks_exact(ne).zip(w.py.chunks_exact(ne));
    let own = vx.chunks_exact(ne).zip(vy.chunks_exact(ne)).zip(agents());
    for (i, (block, ((vx, vy), (px, py)))) in obs.chunks_exact_mut(stride * ne).zip(own).enumerate() {
        let (mine, rest) = block.split_at_mut(4 * ne);
        let (landmarks, rest) = rest.split_at_mut(2 * n * ne);
        let (others, rest) = rest.split_at_mut(2 * (n - 1) * ne);
        for (o, src) in mine.chunks_exact_mut(ne).zip([vx, vy, px, py]) {
            for (o, v) in o.iter_mut().zip(src) {
                *o = *v as f32;
            }
        }
        for ((o, lx), ly) in landmarks.chunks_exact_mut(2 * ne).zip(w.lx.chunks_exact(ne)).zip(w.ly.chunks_exact(ne)) {
            let (ox, oy) = o.split_at_mut(ne);
            rel(ox, lx, px);
            rel(oy, ly, py);
        }
        let others_of_i = agents().enumerate().filter(|&(j, _)| j != i).map(|(_, r)| r);
        for (o, (qx, qy)) in others.chunks_exact_mut(2 * ne).zip(others_of_i) {
            let (ox, oy) = o.split_at_mut(ne);
            rel(ox, qx, px);
            rel(oy, qy, py);
        }
        for (o, occ) in rest.chunks_exact_mut(ne).zip(occ.chunks_exact(ne)).take(n) {
            o.copy_from_slice(occ);
        }
    }
}

/// Which landmarks of one world are occupied ([`occupancy_worlds`] with one world).
#[inline]
pub fn occupancy(p: &WorldParams, s: &WorldState) -> [bool; MAX_AGENTS] {
    let mut flags = [0.0f32; MAX_AGENTS];
    occupancy_worlds(sqrt_lt_threshold(p.occupied_radius), &Positions::of(s), &mut flags[..s.n]);
    flags.map(|f| f != 0.0)
}

/// Write one world's observations (agent-major, `obs.len() / n` floats each, the first
/// [`obs_dim`]`(n)` of them written) into `obs` ([`observe_worlds`] with one world).
#[inline]
pub fn observe(p: &WorldParams, s: &WorldState, obs: &mut [f32]) {
    let n = s.n;
    let w = Positions::of(s);
    let mut occ = [0.0f32; MAX_AGENTS];
    occupancy_worlds(sqrt_lt_threshold(p.occupied_radius), &w, &mut occ[..n]);
    observe_worlds(&w, (&s.vx[..n], &s.vy[..n]), &occ[..n], obs.len() / n, obs);
}

/// The paper's reward (eq. 2-5) on one world's post-step state, for every agent
/// ([`agent_reward`]; [`reward_worlds`] with one world).
#[inline]
pub fn reward(p: &WorldParams, s: &WorldState, task: &Task, beta: f64, rewards: &mut [f64]) {
    let n = s.n;
    let (d, c) = (distances(s), collisions(p, s));
    let hits = c.map(f64::from);
    reward_worlds(n, 1, task, beta, &d[..n], &hits[..n], &mut rewards[..n]);
}

/// Every agent's distance to its own landmark in one world, `d_i` of [`reward`].
#[inline]
pub fn distances(s: &WorldState) -> [f64; MAX_AGENTS] {
    let mut d = [0.0; MAX_AGENTS];
    distances_worlds(&Positions::of(s), &mut d[..s.n]);
    d
}

/// Every agent's collision count in one world (the `c_i` of [`reward`]).
#[inline]
pub fn collisions(p: &WorldParams, s: &WorldState) -> [u32; MAX_AGENTS] {
    collisions_at_radius(p.agent_radius, s)
}

/// [`collisions`] for agents of radius `agent_radius` (m), as the renderer's marks ask for it
/// ([`collisions_worlds`] with one world).
#[inline]
pub fn collisions_at_radius(agent_radius: f64, s: &WorldState) -> [u32; MAX_AGENTS] {
    let mut hits = [0.0; MAX_AGENTS];
    collisions_worlds(sqrt_lt_threshold(agent_radius + agent_radius), &Positions::of(s), &mut hits[..s.n]);
    hits.map(|h| h as u32)
}
