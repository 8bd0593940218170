//! The shared Gaussian actor as a policy: `a ~ N(mu(o_i, onehot(i)), exp(log_std)^2)` for every
//! agent `i` of every world, all rows in one forward. Acts on the batched world
//! ([`BatchPolicy`]) and on one world ([`Policy`], for evaluation and the CLI's rollouts).

use candle_core::{Device, Tensor};
use chrono_env::{BatchPolicy, Policy, ACT_DIM};
use chrono_nn::{standard_normal_pair, Act, ParamLayout, StackedMlp};
use rand_chacha::ChaCha8Rng;

use crate::deal::deal;
use crate::error::{Error, Result};
use crate::layout::{actor_in, ix};
use crate::losses::gaussian_logp;
use crate::normalize::ObsNorm;

/// Write the joint observation of every world (`n * d` floats, agent-major, as
/// [`chrono_env::Env::obs`]) from feature-major batched observations into `joint[e * n * d..]`.
pub(crate) fn joint_rows(obs: &[f32], n_envs: usize, nd: usize, joint: &mut [f32]) {
    for (c, col) in obs[..nd * n_envs].chunks_exact(n_envs).enumerate() {
        for (e, &v) in col.iter().enumerate() {
            joint[e * nd + c] = v;
        }
    }
}

/// Actor input rows `(e, i)` (row `e * n + i`: agent `i`'s observation, then its one-hot
/// index) from joint-observation rows.
pub(crate) fn actor_rows(joint: &[f32], n: usize, d: usize, x: &mut [f32]) {
    let a_in = actor_in(n, d);
    for (row, xr) in x.chunks_exact_mut(a_in).enumerate() {
        let (e, i) = (row / n, row % n);
        xr[..d].copy_from_slice(&joint[e * n * d + i * d..e * n * d + (i + 1) * d]);
        xr[d..].fill(0.0);
        xr[d + i] = 1.0;
    }
}

/// Worlds per chunk of the actor's forward while acting: 4 chunks at the preset's 256 worlds,
/// dealt evenly over 2 or 4 threads; larger chunks leave a thread idle, smaller ones pay
/// candle's per-call overhead more often.
const FORWARD_CHUNK_WORLDS: usize = 64;

/// The actor's weights and buffers. Stochastic (sampling) or deterministic (the mean).
pub struct GaussianActor {
    net: StackedMlp,
    /// The observation normalizer (`mappo.obs-norm`), applied to every joint observation.
    pub(crate) norm: Option<ObsNorm>,
    /// Merge every observation acted on into `norm`'s statistics before normalizing it (while
    /// collecting a rollout); off, the statistics are frozen (evaluation, playing).
    pub(crate) learn_norm: bool,
    log_std: [f32; ACT_DIM],
    n: usize,
    d: usize,
    deterministic: bool,
    joint: Vec<f32>,
    x: Vec<f32>,
    /// Means of the last forward, row-major `[rows, 2]`.
    pub(crate) mean: Vec<f32>,
    /// Sampled actions of the last `act_batch`, row-major `[rows, 2]`.
    pub(crate) sampled: Vec<f32>,
    /// Log-densities of `sampled`, `[rows]`.
    pub(crate) logp: Vec<f32>,
    /// The first internal fault met while acting (the traits cannot return one).
    pub(crate) fault: Option<Error>,
    /// Threads the forward's chunks are computed on (`mappo.threads` while collecting; 1 to
    /// evaluate and play).
    pub(crate) threads: usize,
}

impl GaussianActor {
    /// The actor of `params` in `layout`, normalizing its observations with `norm` (frozen).
    pub(crate) fn new(
        layout: &ParamLayout,
        params: &[f32],
        norm: Option<ObsNorm>,
        deterministic: bool,
    ) -> Result<Self> {
        let net = StackedMlp::from_flat_stack(layout, params, ix::ACTOR, 1, &Device::Cpu)?;
        let s = &layout.specs[ix::LOG_STD];
        let log_std = [params[s.offset], params[s.offset + 1]];
        Ok(GaussianActor {
            net,
            norm,
            learn_norm: false,
            log_std,
            n: layout.n_agents,
            d: layout.obs_dim,
            deterministic,
            joint: Vec::new(),
            x: Vec::new(),
            mean: Vec::new(),
            sampled: Vec::new(),
            logp: Vec::new(),
            fault: None,
            threads: 1,
        })
    }

    /// The actions' log standard deviations.
    pub fn log_std(&self) -> [f32; ACT_DIM] {
        self.log_std
    }

    /// The joint-observation rows of the last [`BatchPolicy::act_batch`] (`[n_envs, n * d]`),
    /// normalized when the actor normalizes.
    pub(crate) fn joint(&self) -> &[f32] {
        &self.joint
    }
    /// The actor-input rows of the last [`BatchPolicy::act_batch`] (`[n_envs * n, d + n]`).
    pub(crate) fn inputs(&self) -> &[f32] {
        &self.x
    }

    /// Means `[rows, 2]` of the actor-input rows `x` into `self.mean`: in chunks of
    /// [`FORWARD_CHUNK_WORLDS`] worlds, dealt round-robin over `self.threads` threads. A row's
    /// mean does not depend on the chunk it is computed in (each output is one dot product per
    /// layer in the kernel's fixed order), so neither the chunks nor the thread count move a bit.
    fn forward(&mut self, rows: usize) -> Result<()> {
        let a_in = actor_in(self.n, self.d);
        let per = FORWARD_CHUNK_WORLDS * self.n;
        let chunks: Vec<&[f32]> = self.x[..rows * a_in].chunks(per * a_in).collect();
        let net = &self.net;
        let means = deal(self.threads, &chunks, |x: &&[f32]| -> Result<Vec<f32>> {
            let t = Tensor::from_slice(x, (1, x.len() / a_in, a_in), &Device::Cpu)?;
            Ok(net.forward(&t, Act::Identity)?.out.flatten_all()?.to_vec1::<f32>()?)
        })?;
        self.mean.clear();
        for m in means {
            self.mean.extend(m);
        }
        Ok(())
    }

    fn act_rows(&mut self, obs: &[f32], n_envs: usize, rng: &mut ChaCha8Rng) -> Result<()> {
        let (n, d) = (self.n, self.d);
        let rows = n_envs * n;
        self.joint.resize(n_envs * n * d, 0.0);
        self.x.resize(rows * actor_in(n, d), 0.0);
        joint_rows(obs, n_envs, n * d, &mut self.joint);
        if let Some(norm) = &mut self.norm {
            if self.learn_norm {
                norm.update(&self.joint);
            }
            norm.apply(&mut self.joint);
        }
        actor_rows(&self.joint, n, d, &mut self.x);
        self.forward(rows)?;
        self.sampled.resize(rows * ACT_DIM, 0.0);
        self.logp.resize(rows, 0.0);
        if self.deterministic {
            self.sampled.copy_from_slice(&self.mean);
        } else {
            let std = self.log_std.map(|l| l.exp());
            for (r, (a, m)) in self.sampled.chunks_exact_mut(ACT_DIM).zip(self.mean.chunks_exact(ACT_DIM)).enumerate() {
                let (z0, z1) = standard_normal_pair(rng);
                a[0] = m[0] + std[0] * z0 as f32;
                a[1] = m[1] + std[1] * z1 as f32;
                self.logp[r] = gaussian_logp(a, m, &self.log_std) as f32;
            }
        }
        Ok(())
    }
}

impl BatchPolicy for GaussianActor {
    /// Sample (or, deterministic, take the mean of) every agent's action in every world. The
    /// env clips the forces to [-1, 1]; the log-densities are of the unclipped samples.
    fn act_batch(&mut self, obs: &[f32], n_envs: usize, actions: &mut [f32], rng: &mut ChaCha8Rng) {
        if let Err(e) = self.act_rows(obs, n_envs, rng) {
            self.fault.get_or_insert(e);
            actions.fill(0.0);
            return;
        }
        let n = self.n;
        for (row, a) in self.sampled.chunks_exact(ACT_DIM).enumerate() {
            let (e, i) = (row / n, row % n);
            actions[(2 * i) * n_envs + e] = a[0];
            actions[(2 * i + 1) * n_envs + e] = a[1];
        }
    }
}

impl Policy for GaussianActor {
    /// One world (agent-major `obs`, as [`chrono_env::Env::obs`]): sampled or mean actions,
    /// clipped to [-1, 1].
    fn act(&mut self, obs: &[f32], actions: &mut [f32], rng: &mut ChaCha8Rng) {
        // One world's agent-major observation is its feature-major layout with n_envs = 1.
        if let Err(e) = self.act_rows(obs, 1, rng) {
            self.fault.get_or_insert(e);
            actions.fill(0.0);
            return;
        }
        for (a, s) in actions.iter_mut().zip(&self.sampled) {
            *a = s.clamp(-1.0, 1.0);
        }
    }
}
