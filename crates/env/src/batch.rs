//! Many worlds of one task stepped together, as a struct of arrays.
//!
//! Every per-agent quantity is one flat array indexed `agent * n_envs + env`, so each stage of
//! the step (forces, contacts, integration, distances, collisions, occupancy, reward) is a loop
//! over contiguous memory that the compiler vectorizes. The floating-point operations are the
//! same, in the same order, as in [`crate::Env::step`]: env `e` of a batch follows bit for bit a
//! single [`crate::Env`] reset from [`BatchEnv::env_rng`]`(seed, e)` (tested in `tests/`).
//! All worlds share the step counter; when the episode ends, all are reset at once, and `obs()`
//! then holds the first observation of the new episode (auto-reset, as vectorized RL envs do).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::EnvConfig;
use crate::error::EnvError;
use crate::params::CONTACT_CUTOFF;
use crate::physics::clip_action;
use crate::physics::softplus;
use crate::scenario::{self, obs_dim};
use crate::state::WorldState;
use crate::task::Task;

/// A batch of `n_envs` worlds of the same task, each with its own reset stream.
#[derive(Debug, Clone)]
pub struct BatchEnv {
    cfg: EnvConfig,
    task: Task,
    n: usize,
    n_envs: usize,
    t: usize,
    px: Vec<f64>,
    py: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    lx: Vec<f64>,
    ly: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    dist: Vec<f64>,
    hits: Vec<f64>,
    occ: Vec<f32>,
    obs: Vec<f32>,
    rewards: Vec<f64>,
    rngs: Vec<ChaCha8Rng>,
}

impl BatchEnv {
    /// The reset stream of env `e` of a batch seeded with `seed`: ChaCha8 stream `e` of `seed`.
    pub fn env_rng(seed: u64, e: usize) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(e as u64);
        r
    }

    /// `n_envs` worlds of `task`; call [`BatchEnv::reset_all`] before stepping.
    pub fn new(cfg: &EnvConfig, task: Task, n_envs: usize, seed: u64) -> Result<Self, EnvError> {
        cfg.init(task)?; // same validation as a single world
        if n_envs == 0 {
            return Err(EnvError::range("envs", 0, "must be at least 1"));
        }
        let n = cfg.scenario.n_agents;
        let z = vec![0.0; n * n_envs];
        Ok(BatchEnv {
            cfg: *cfg,
            task,
            n,
            n_envs,
            t: 0,
            px: z.clone(),
            py: z.clone(),
            vx: z.clone(),
            vy: z.clone(),
            lx: z.clone(),
            ly: z.clone(),
            fx: z.clone(),
            fy: z.clone(),
            dist: z.clone(),
            hits: z,
            occ: vec![0.0; n * n_envs],
            obs: vec![0.0; n_envs * n * obs_dim(n)],
            rewards: vec![0.0; n_envs * n],
            rngs: (0..n_envs).map(|e| Self::env_rng(seed, e)).collect(),
        })
    }

    /// Reset every world from its own stream.
    pub fn reset_all(&mut self) {
        let (n, ne) = (self.n, self.n_envs);
        let mut s = WorldState::zeros(n);
        for e in 0..ne {
            scenario::reset(&self.cfg.scenario, &mut s, &mut self.rngs[e]);
            for i in 0..n {
                let k = i * ne + e;
                (self.px[k], self.py[k], self.vx[k], self.vy[k]) = (s.px[i], s.py[i], 0.0, 0.0);
                (self.lx[k], self.ly[k]) = (s.lx[i], s.ly[i]);
            }
        }
        self.t = 0;
        self.rewards.fill(0.0);
        self.occupancy();
        self.observe();
    }

    /// Step every world with `actions` (env-major, then agent-major: `actions[(e * n + i) * 2]`).
    /// Returns true when this step ended the episode (all worlds were then reset).
    pub fn step(&mut self, actions: &[f32]) -> bool {
        let (n, ne) = (self.n, self.n_envs);
        assert_eq!(actions.len(), ne * n * 2, "actions: one (x, y) per agent per env");
        let p = self.cfg.world;
        // Stage 1: action forces.
        for i in 0..n {
            for e in 0..ne {
                let a = &actions[(e * n + i) * 2..];
                self.fx[i * ne + e] = clip_action(a[0]) * p.sensitivity;
                self.fy[i * ne + e] = clip_action(a[1]) * p.sensitivity;
            }
        }
        // Stage 2: contact forces, pairs in the reference order.
        let dist_min = p.agent_radius + p.agent_radius;
        let k = p.contact_margin;
        let reach = dist_min + CONTACT_CUTOFF * k;
        let reach2 = reach * reach;
        for a in 0..n {
            for b in (a + 1)..n {
                for e in 0..ne {
                    let (ia, ib) = (a * ne + e, b * ne + e);
                    let dx = self.px[ia] - self.px[ib];
                    let dy = self.py[ia] - self.py[ib];
                    let d2 = dx * dx + dy * dy;
                    if d2 >= reach2 || d2 == 0.0 {
                        continue;
                    }
                    let dist = d2.sqrt();
                    let pen = softplus(-(dist - dist_min) / k) * k;
                    let fx = p.contact_force * dx / dist * pen;
                    let fy = p.contact_force * dy / dist * pen;
                    self.fx[ia] += fx;
                    self.fy[ia] += fy;
                    self.fx[ib] -= fx;
                    self.fy[ib] -= fy;
                }
            }
        }
        // Stage 3: integrate (one flat pass over all agents of all worlds).
        let keep = 1.0 - p.damping;
        for (((vx, vy), (px, py)), (fx, fy)) in self
            .vx
            .iter_mut()
            .zip(self.vy.iter_mut())
            .zip(self.px.iter_mut().zip(self.py.iter_mut()))
            .zip(self.fx.iter().zip(self.fy.iter()))
        {
            *vx = *vx * keep + fx / p.mass * p.dt;
            *vy = *vy * keep + fy / p.mass * p.dt;
            *px += *vx * p.dt;
            *py += *vy * p.dt;
        }
        // Stage 4: reward on the post-step state.
        for (((d, (px, py)), lx), ly) in
            self.dist.iter_mut().zip(self.px.iter().zip(self.py.iter())).zip(self.lx.iter()).zip(self.ly.iter())
        {
            let dx = px - lx;
            let dy = py - ly;
            *d = (dx * dx + dy * dy).sqrt();
        }
        self.hits.fill(0.0);
        for a in 0..n {
            for b in (a + 1)..n {
                for e in 0..ne {
                    let (ia, ib) = (a * ne + e, b * ne + e);
                    let dx = self.px[ia] - self.px[ib];
                    let dy = self.py[ia] - self.py[ib];
                    let hit = if (dx * dx + dy * dy).sqrt() < dist_min { 1.0 } else { 0.0 };
                    self.hits[ia] += hit;
                    self.hits[ib] += hit;
                }
            }
        }
        let beta = self.cfg.scenario.beta;
        for i in 0..n {
            let prec = self.task.precedent(i);
            for e in 0..ne {
                let di = self.dist[i * ne + e];
                let order = match prec {
                    Some(j) => beta * (self.dist[j * ne + e] - di).max(0.0),
                    None => 0.0,
                };
                self.rewards[e * n + i] = -di - self.hits[i * ne + e] - order;
            }
        }
        self.t += 1;
        if self.t >= self.cfg.scenario.episode_len {
            self.reset_all_keep_rewards();
            return true;
        }
        self.occupancy();
        self.observe();
        false
    }

    fn reset_all_keep_rewards(&mut self) {
        let r = std::mem::take(&mut self.rewards);
        self.reset_all();
        self.rewards = r;
    }

    /// Stage 5a: the occupied flag of every landmark of every world.
    fn occupancy(&mut self) {
        let (n, ne) = (self.n, self.n_envs);
        let r = self.cfg.world.occupied_radius;
        self.occ.fill(0.0);
        for k in 0..n {
            for i in 0..n {
                for e in 0..ne {
                    let dx = self.px[i * ne + e] - self.lx[k * ne + e];
                    let dy = self.py[i * ne + e] - self.ly[k * ne + e];
                    if (dx * dx + dy * dy).sqrt() < r {
                        self.occ[k * ne + e] = 1.0;
                    }
                }
            }
        }
    }

    /// Stage 5b: observations, in the layout of [`crate::scenario::observe`].
    fn observe(&mut self) {
        let (n, ne) = (self.n, self.n_envs);
        let d = obs_dim(n);
        for e in 0..ne {
            for i in 0..n {
                let o = &mut self.obs[(e * n + i) * d..(e * n + i + 1) * d];
                let me = i * ne + e;
                let (x, y) = (self.px[me], self.py[me]);
                o[0] = self.vx[me] as f32;
                o[1] = self.vy[me] as f32;
                o[2] = x as f32;
                o[3] = y as f32;
                let mut c = 4;
                for k in 0..n {
                    o[c] = (self.lx[k * ne + e] - x) as f32;
                    o[c + 1] = (self.ly[k * ne + e] - y) as f32;
                    c += 2;
                }
                for j in (0..n).filter(|&j| j != i) {
                    o[c] = (self.px[j * ne + e] - x) as f32;
                    o[c + 1] = (self.py[j * ne + e] - y) as f32;
                    c += 2;
                }
                for k in 0..n {
                    o[c + k] = self.occ[k * ne + e];
                }
            }
        }
    }

    /// Observations of every agent of every world: env-major, then agent-major.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// Rewards of the last step: `rewards()[e * n + i]`.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }
    /// Number of worlds.
    pub fn n_envs(&self) -> usize {
        self.n_envs
    }
    /// Number of agents per world.
    pub fn n_agents(&self) -> usize {
        self.n
    }
}
