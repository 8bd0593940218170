//! `Maddpg`: all agents' actors, centralized critics, their targets and Adam state, and the
//! update of eq. 8-10 as one batched computation over agents.

use candle_core::{CpuStorage, Device, Storage, Tensor};
use rand_chacha::ChaCha8Rng;

use crate::adam::{AdamHyper, AdamState};
use crate::config::{ActorOutputInit, MaddpgConfig};
use crate::error::{Error, Result};
use crate::kernels::{bias_act, out_bwd_mask, rank_k_bias_relu, relu_bwd, Act};
use crate::mlp::Net;
use crate::noise::{add_gaussian_noise, standard_normal_pair};
use crate::params::{ix, ParamLayout};
use crate::replay::{Batch, ACT_DIM};
use crate::snapshot::ActorSnapshot;

/// Rows per chunk of the forward/backward passes (gradients are summed over chunks). 128 rows
/// keep a chunk's `[N, 128, 64]` activations (~100 KB each for N=3) in L2; see
/// docs/maddpg-notes.md for the measurement.
pub const CHUNK_ROWS: usize = 128;

/// Losses of one update, one entry per agent.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateStats {
    /// Critic loss `mean_k (Q_i(x_k, a_k) - y_k)^2` before the step (with twin critics, the
    /// mean of agent `i`'s two critics' losses).
    pub critic_loss: Vec<f32>,
    /// Actor loss `-mean_k Q_i(x_k, .., mu_i(o_k^i), ..) + action_reg * mean(pre_tanh^2)`,
    /// evaluated with the critic after its step (the one the actor gradient uses); `None` on an
    /// update whose actor step `maddpg.policy-delay` skips.
    pub actor_loss: Option<Vec<f32>>,
    /// `mean_k Q_i` of the replayed actions before the critic step.
    pub q_mean: Vec<f32>,
}

/// MADDPG learner for `N` agents. Plain data (flat `f32` vectors): `Clone` is a deep copy and
/// the type is `Send + Sync`, so Reptile can clone it onto worker threads.
#[derive(Debug, Clone)]
pub struct Maddpg {
    cfg: MaddpgConfig,
    layout: ParamLayout,
    online: Vec<f32>,
    target: Vec<f32>,
    adam: AdamState,
    updates: u64,
    grads: Vec<f32>,
    next_x: Vec<f32>,
    /// While true the actors' learning rate is 0 (a critic-only warm-up); not saved.
    actor_frozen: bool,
    /// Factor on both learning rates (a learning-rate schedule sets it before each update
    /// round); not saved. 1 unless set.
    lr_scale: f64,
}

/// Copy a (contiguous after `contiguous()`) f32 CPU tensor into `dst`.
pub(crate) fn read_into(t: &Tensor, dst: &mut [f32]) -> Result<()> {
    let t = t.contiguous()?;
    let (storage, layout) = t.storage_and_layout();
    let src = match (&*storage, layout.contiguous_offsets()) {
        (Storage::Cpu(CpuStorage::F32(v)), Some((a, b))) => &v[a..b],
        _ => {
            return Err(Error::Mismatch {
                what: "tensor storage",
                expected: "contiguous f32 on the CPU".into(),
                got: format!("{:?} {:?}", t.dtype(), t.device().location()),
            })
        }
    };
    if src.len() != dst.len() {
        return Err(Error::Mismatch {
            what: "tensor size",
            expected: dst.len().to_string(),
            got: src.len().to_string(),
        });
    }
    dst.copy_from_slice(src);
    Ok(())
}

fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    let mut v = vec![0.0; t.elem_count()];
    read_into(t, &mut v)?;
    Ok(v)
}

impl Maddpg {
    /// Fresh learner (use [`MaddpgConfig::init`], which validates `cfg` first).
    pub(crate) fn new(cfg: MaddpgConfig, n_agents: usize, obs_dim: usize, rng: &mut ChaCha8Rng) -> Result<Self> {
        let layout = ParamLayout::with_critics(n_agents, obs_dim, cfg.hidden, cfg.critics_per_agent())
            .with_prior(cfg.actor_prior);
        let mut online = layout.init(rng);
        if cfg.actor_output_init == ActorOutputInit::Zero {
            // The same draws as `uniform` (every other tensor is float for float the default
            // init), then the output layer set to zero.
            for k in [ix::A_B3, ix::A_W3] {
                let s = &layout.specs[k];
                online[s.offset..s.offset + s.len].fill(0.0);
            }
        }
        Self::from_parts(cfg, layout, online.clone(), online, None, 0)
    }

    pub(crate) fn from_parts(
        cfg: MaddpgConfig,
        layout: ParamLayout,
        online: Vec<f32>,
        target: Vec<f32>,
        adam: Option<AdamState>,
        updates: u64,
    ) -> Result<Self> {
        if layout.n_agents == 0 || layout.obs_dim == 0 {
            return Err(Error::Mismatch {
                what: "learner (n_agents, obs_dim)",
                expected: "both >= 1".into(),
                got: format!("({}, {})", layout.n_agents, layout.obs_dim),
            });
        }
        if layout.hidden != cfg.hidden {
            return Err(Error::Mismatch {
                what: "hidden units (maddpg.hidden vs parameters)",
                expected: cfg.hidden.to_string(),
                got: layout.hidden.to_string(),
            });
        }
        if layout.critics_per_agent != cfg.critics_per_agent() {
            return Err(Error::Mismatch {
                what: "critics per agent (maddpg.twin-critics vs parameters)",
                expected: cfg.critics_per_agent().to_string(),
                got: layout.critics_per_agent.to_string(),
            });
        }
        if layout.actor_prior != cfg.actor_prior {
            return Err(Error::Mismatch {
                what: "actor output prior (maddpg.actor-prior: expected = the config's, got = the parameters'; a checkpoint continues with the prior it was trained with)",
                expected: cfg.actor_prior.name().to_string(),
                got: layout.actor_prior.name().to_string(),
            });
        }
        if !layout.actor_prior.fits(layout.n_agents, layout.obs_dim) {
            return Err(Error::Mismatch {
                what: "observation floats per agent for maddpg.actor-prior (pd reads the env's own-landmark floats, scripted also the context's wait distance)",
                expected: format!(">= {}", layout.actor_prior.min_obs_dim(layout.n_agents)),
                got: layout.obs_dim.to_string(),
            });
        }
        let len = layout.total_len;
        for (what, v) in [("online parameters", &online), ("target parameters", &target)] {
            if v.len() != len {
                return Err(Error::Length { what, expected: len, got: v.len() });
            }
        }
        let adam = adam.unwrap_or_else(|| AdamState::new(len));
        if adam.m.len() != len || adam.v.len() != len {
            return Err(Error::Length { what: "Adam moments", expected: len, got: adam.m.len().min(adam.v.len()) });
        }
        Ok(Self {
            cfg,
            layout,
            online,
            target,
            adam,
            updates: 0,
            grads: vec![0.0; len],
            next_x: Vec::new(),
            actor_frozen: false,
            lr_scale: 1.0,
        }
        .with_updates(updates))
    }

    fn with_updates(mut self, updates: u64) -> Self {
        self.updates = updates;
        self
    }

    /// The configuration this learner was built with.
    pub fn config(&self) -> &MaddpgConfig {
        &self.cfg
    }
    /// Parameter names, shapes and offsets.
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }
    /// Number of agents `N`.
    pub fn n_agents(&self) -> usize {
        self.layout.n_agents
    }
    /// Observation floats per agent.
    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }
    /// Gradient updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Adam state (moments and step count).
    pub fn adam(&self) -> &AdamState {
        &self.adam
    }

    /// All online actor and critic parameters, flat, tensor by tensor in sorted name order
    /// (see [`ParamLayout`]). This is Reptile's theta / phi.
    pub fn params(&self) -> &[f32] {
        &self.online
    }
    /// Mutable view of [`Maddpg::params`] (targets and Adam state are untouched).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.online
    }
    /// Replace all online parameters (same layout as [`Maddpg::params`]).
    pub fn set_params(&mut self, flat: &[f32]) -> Result<()> {
        if flat.len() != self.online.len() {
            return Err(Error::Length { what: "set_params", expected: self.online.len(), got: flat.len() });
        }
        self.online.copy_from_slice(flat);
        Ok(())
    }
    /// Target parameters, same layout as [`Maddpg::params`].
    pub fn target_params(&self) -> &[f32] {
        &self.target
    }
    /// Freeze (true) or release the actors: frozen, an update moves only the critics (the
    /// actors' Adam step has learning rate 0). For a critic-only warm-up when fine-tuning.
    pub fn set_actor_frozen(&mut self, frozen: bool) {
        self.actor_frozen = frozen;
    }
    /// Scale both learning rates by `scale` (in [0, 1] for a decay) from the next update on.
    /// For a learning-rate schedule; the configured rates are unchanged.
    pub fn set_lr_scale(&mut self, scale: f64) {
        self.lr_scale = scale;
    }
    /// Mutable view of [`Maddpg::target_params`] (Reptile moves target networks like weights).
    pub fn target_params_mut(&mut self) -> &mut [f32] {
        &mut self.target
    }
    /// Reptile's meta step `theta <- theta + eps * (phi - theta)` on the online parameters.
    pub fn lerp_params_towards(&mut self, phi: &[f32], eps: f32) -> Result<()> {
        if phi.len() != self.online.len() {
            return Err(Error::Length {
                what: "lerp_params_towards: phi",
                expected: self.online.len(),
                got: phi.len(),
            });
        }
        for (t, &p) in self.online.iter_mut().zip(phi) {
            *t += eps * (p - *t);
        }
        Ok(())
    }
    /// Hard copy online -> target (e.g. at the start of a Reptile inner loop).
    pub fn sync_targets(&mut self) {
        self.target.copy_from_slice(&self.online);
    }
    /// Zero the Adam moments and step count.
    pub fn reset_optimizer(&mut self) {
        self.adam = AdamState::new(self.layout.total_len);
    }

    /// Online parameters as named candle tensors (fresh copies), in sorted name order.
    /// Shapes: weights `[N, in, out]`, biases `[N, out]`.
    pub fn named_params(&self) -> Result<Vec<(String, Tensor)>> {
        self.layout
            .specs
            .iter()
            .map(|s| {
                let data = &self.online[s.offset..s.offset + s.len];
                Ok((s.name.clone(), Tensor::from_slice(data, s.shape.as_slice(), &Device::Cpu)?))
            })
            .collect()
    }

    /// Set online parameters from named tensors: every name of [`Maddpg::named_params`] must
    /// appear with the same shape (order does not matter; unknown names are errors).
    pub fn set_named_params(&mut self, params: &[(String, Tensor)]) -> Result<()> {
        if params.len() != self.layout.specs.len() {
            return Err(Error::Param {
                name: "*".into(),
                reason: format!("expected {} tensors, got {}", self.layout.specs.len(), params.len()),
            });
        }
        let mut flat = self.online.clone();
        for (name, t) in params {
            let Some(s) = self.layout.specs.iter().find(|s| &s.name == name) else {
                return Err(Error::Param { name: name.clone(), reason: "not a parameter of this learner".into() });
            };
            if t.dims() != s.shape.as_slice() {
                return Err(Error::Param {
                    name: name.clone(),
                    reason: format!("shape {:?}, expected {:?}", t.dims(), s.shape),
                });
            }
            let t = t.to_dtype(candle_core::DType::F32)?.to_device(&Device::Cpu)?;
            read_into(&t, &mut flat[s.offset..s.offset + s.len])?;
        }
        self.online = flat;
        Ok(())
    }

    /// Copy of the actors' weights for fast batch-1 acting.
    pub fn actor_snapshot(&self) -> ActorSnapshot {
        ActorSnapshot::from_flat(&self.layout, &self.online[..self.layout.actor_len])
    }

    /// Refresh `snap` with the current actor weights (no allocation).
    pub fn write_actor_snapshot(&self, snap: &mut ActorSnapshot) -> Result<()> {
        snap.set_weights(&self.layout, &self.online[..self.layout.actor_len])
    }

    /// Deterministic joint action `mu_i(o_i)` for every agent through candle (the reference
    /// path; [`ActorSnapshot`] is the fast one). `obs`: `N*D`, `actions`: `N*2`.
    pub fn act_deterministic(&self, obs: &[f32], actions: &mut [f32]) -> Result<()> {
        let (n, d) = (self.layout.n_agents, self.layout.obs_dim);
        if obs.len() != n * d {
            return Err(Error::Length { what: "act: obs", expected: n * d, got: obs.len() });
        }
        if actions.len() != n * ACT_DIM {
            return Err(Error::Length { what: "act: actions", expected: n * ACT_DIM, got: actions.len() });
        }
        let dev = Device::Cpu;
        let actor = Net::from_flat(&self.layout, &self.online, 0, &dev)?;
        let x = Tensor::from_slice(obs, (n, 1, d), &dev)?;
        read_into(&actor.forward(&x, Act::Identity)?.out, actions)?;
        self.layout.actor_prior.add_stacked(obs, d, 1, 0, 1, actions);
        actions.iter_mut().for_each(|a| *a = a.tanh());
        Ok(())
    }

    /// [`Maddpg::act_deterministic`] plus Gaussian noise of standard deviation `std`, clipped to
    /// [-1, 1] (one Box-Muller pair per agent from `rng`; none when `std == 0`).
    pub fn act_with_noise(&self, obs: &[f32], actions: &mut [f32], std: f32, rng: &mut ChaCha8Rng) -> Result<()> {
        self.act_deterministic(obs, actions)?;
        add_gaussian_noise(actions, std, rng);
        Ok(())
    }

    /// `Q_i(x_k, a_k)` of the online critics on the batch's replayed actions, `[N, B]` (with twin
    /// critics, the first of each agent's two: the one its actor follows).
    pub fn q_values(&self, batch: &Batch) -> Result<Vec<f32>> {
        self.check_batch(batch)?;
        let l = &self.layout;
        let (n, b, c) = (l.n_agents, batch.len(), l.critic_in());
        let dev = Device::Cpu;
        let critic = Net::from_flat_stack(l, &self.online, ix::CRITIC, n, &dev)?;
        let x = Tensor::from_slice(&batch.x, (1, b, c), &dev)?.broadcast_as((n, b, c))?;
        to_vec(&critic.forward(&x, Act::Identity)?.out)
    }

    /// One gradient step of every agent's critic (eq. 9) then actor (eq. 8), then the soft
    /// target update (eq. 10), all on the same `batch`.
    ///
    /// Order of operations (all agents at once, as a batch dimension):
    /// 1. target actions `mu'_j(o'_j)` of all agents, once (plus clipped Gaussian noise from
    ///    `rng` if `maddpg.target-noise > 0`; no draw otherwise);
    /// 2. `y_i = r_i + gamma Q'_i(x', a'_1..a'_N)` (no terminal mask: MPE episodes only
    ///    truncate, so the last step is bootstrapped); with twin critics `Q'_i` is the smaller
    ///    of agent `i`'s two target critics, and both critics regress onto the same `y_i`;
    /// 3. critic step on `mean (Q_i(x, a) - y_i)^2`;
    /// 4. actor step on `-mean Q_i(x, a_1..mu_i(o_i)..a_N) + action_reg mean(pre_tanh^2)`,
    ///    through the critic *after* step 3 (as openai/maddpg); the critic's own parameters get
    ///    no gradient from this loss;
    /// 5. `target <- (1 - tau) target + tau online` for actors and critics.
    ///
    /// Steps 4 and 5 run on every `maddpg.policy-delay`-th update only (counting from update 0).
    /// On `Err(NonFinite)` from the actor step the critic step has already been applied.
    pub fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<UpdateStats> {
        self.check_batch(batch)?;
        let (critic_loss, q_mean) = self.critic_grads(batch, rng)?;
        let t = self.adam.step + 1;
        let (h_critic, h_actor) =
            (self.hyper(self.cfg.critic_lr), self.hyper(if self.actor_frozen { 0.0 } else { self.cfg.actor_lr }));
        let n_specs = self.layout.specs.len();
        self.adam.step_tensors(
            &self.layout,
            ix::CRITIC..n_specs,
            &mut self.online,
            &mut self.grads,
            h_critic,
            t,
            self.updates,
        )?;
        let actor_loss = if self.updates % self.cfg.policy_delay == 0 {
            let loss = self.actor_grads(batch)?;
            self.adam.step_tensors(
                &self.layout,
                0..ix::CRITIC,
                &mut self.online,
                &mut self.grads,
                h_actor,
                t,
                self.updates,
            )?;
            soft_update(&mut self.target, &self.online, self.cfg.tau as f32);
            Some(loss)
        } else {
            None
        };
        self.adam.step = t;
        self.updates += 1;
        Ok(UpdateStats { critic_loss, actor_loss, q_mean })
    }

    fn hyper(&self, lr: f64) -> AdamHyper {
        AdamHyper {
            lr: lr * self.lr_scale,
            beta1: self.cfg.adam_beta1,
            beta2: self.cfg.adam_beta2,
            eps: self.cfg.adam_eps,
            max_norm: self.cfg.max_grad_norm,
        }
    }

    fn check_batch(&self, batch: &Batch) -> Result<()> {
        let (n, d) = (self.layout.n_agents, self.layout.obs_dim);
        if batch.n_agents() != n || batch.obs_dim() != d {
            return Err(Error::Mismatch {
                what: "batch (n_agents, obs_dim) vs learner",
                expected: format!("({n}, {d})"),
                got: format!("({}, {})", batch.n_agents(), batch.obs_dim()),
            });
        }
        if batch.is_empty() {
            return Err(Error::Mismatch { what: "batch size", expected: ">= 1".into(), got: "0".into() });
        }
        Ok(())
    }

    /// Steps 1-3 without the Adam step: critic gradients of `mean (Q_i - y_i)^2` into
    /// `self.grads[critic]`; returns (critic loss, mean Q) per agent.
    ///
    /// The batch is processed in chunks of [`CHUNK_ROWS`] rows whose gradients are summed: the
    /// activations of a chunk stay in the L2 cache (measured: per-row cost grows ~40% from B=64
    /// to B=1024 without chunking).
    pub(crate) fn critic_grads(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> Result<(Vec<f32>, Vec<f32>)> {
        let l = &self.layout;
        let (n, d, b, prior) = (l.n_agents, l.obs_dim, batch.len(), l.actor_prior);
        // K * N critics: agent i's are stack slices i and N + i.
        let (k_per, kn) = (l.critics_per_agent, l.critics_per_agent * l.n_agents);
        let (smooth, smooth_clip) = (self.cfg.target_noise as f32, self.cfg.target_noise_clip as f32);
        let c = l.critic_in();
        let dev = Device::Cpu;
        let gamma = self.cfg.gamma as f32;
        let t_actor = Net::from_flat(l, &self.target, 0, &dev)?;
        let t_critic = Net::from_flat(l, &self.target, ix::CRITIC, &dev)?;
        let critic = Net::from_flat(l, &self.online, ix::CRITIC, &dev)?;
        let nobs_all = Tensor::from_slice(&batch.next_obs, (n, b, d), &dev)?;
        let x_all = Tensor::from_slice(&batch.x, (b, c), &dev)?;
        let critic_range = l.specs[ix::CRITIC].offset..l.total_len;
        self.grads[critic_range].fill(0.0);
        let (mut se, mut qs) = (vec![0f64; n], vec![0f64; n]);
        let scale = 2.0 / b as f32;
        for k0 in (0..b).step_by(CHUNK_ROWS) {
            let m = CHUNK_ROWS.min(b - k0);
            // 1. Target actions of all agents, once, then the joint next input x' = (o', a').
            let nobs = nobs_all.narrow(1, k0, m)?;
            let mut next_act = to_vec(&t_actor.forward(&nobs, Act::Identity)?.out)?;
            prior.add_stacked(&batch.next_obs, d, b, k0, m, &mut next_act);
            next_act.iter_mut().for_each(|a| *a = a.tanh());
            if smooth > 0.0 {
                smooth_target_actions(&mut next_act, smooth, smooth_clip, rng);
            }
            self.next_x.resize(m * c, 0.0);
            for r in 0..m {
                let k = k0 + r;
                let row = &mut self.next_x[r * c..(r + 1) * c];
                row[..n * d].copy_from_slice(&batch.next_obs_joint[k * n * d..(k + 1) * n * d]);
                for i in 0..n {
                    let src = (i * m + r) * ACT_DIM;
                    row[n * d + i * ACT_DIM..n * d + (i + 1) * ACT_DIM].copy_from_slice(&next_act[src..src + ACT_DIM]);
                }
            }
            // 2. All K * N target critics see the same x': one matrix broadcast over critics.
            let next_x = Tensor::from_slice(&self.next_x[..m * c], (1, m, c), &dev)?.broadcast_as((kn, m, c))?;
            let q_next = to_vec(&t_critic.forward(&next_x, Act::Identity)?.out)?;
            // 3. Critic loss and its gradient.
            let x = x_all.narrow(0, k0, m)?.unsqueeze(0)?.broadcast_as((kn, m, c))?;
            let fwd = critic.forward(&x, Act::Identity)?;
            let q = to_vec(&fwd.out)?;
            let mut dq = vec![0f32; kn * m];
            for i in 0..n {
                for r in 0..m {
                    // Clipped double Q: the smaller of agent i's target critics (K = 1: its one).
                    let q_min = (1..k_per).fold(q_next[i * m + r], |a, k| a.min(q_next[(k * n + i) * m + r]));
                    let y = batch.rew[i * b + k0 + r] + gamma * q_min;
                    for k in 0..k_per {
                        let j = (k * n + i) * m + r;
                        let err = q[j] - y;
                        dq[j] = scale * err;
                        se[i] += err as f64 * err as f64;
                    }
                    qs[i] += q[i * m + r] as f64;
                }
            }
            let dq = Tensor::from_vec(dq, (kn, m, 1), &dev)?;
            let grads = critic.backward_params(&x, &fwd, &dq)?;
            self.accumulate(ix::CRITIC, &grads)?;
        }
        let critic_loss: Vec<f32> = se.iter().map(|v| (v / (b * k_per) as f64) as f32).collect();
        let q_mean: Vec<f32> = qs.iter().map(|v| (v / b as f64) as f32).collect();
        if let Some(i) = critic_loss.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { what: "critic loss".into(), agent: i, update: self.updates });
        }
        Ok((critic_loss, q_mean))
    }

    /// Add the six gradient tensors of the net starting at spec `first` into `self.grads`.
    fn accumulate(&mut self, first: usize, grads: &[Tensor; 6]) -> Result<()> {
        for (k, g) in grads.iter().enumerate() {
            let s = &self.layout.specs[first + k];
            let g = g.contiguous()?;
            let (storage, layout) = g.storage_and_layout();
            let src = match (&*storage, layout.contiguous_offsets()) {
                (Storage::Cpu(CpuStorage::F32(v)), Some((a, b))) if b - a == s.len => &v[a..b],
                _ => {
                    return Err(Error::Mismatch {
                        what: "gradient tensor",
                        expected: format!("{} contiguous f32", s.len),
                        got: format!("{:?} {:?}", g.dtype(), g.dims()),
                    })
                }
            };
            for (dst, &v) in self.grads[s.offset..s.offset + s.len].iter_mut().zip(src) {
                *dst += v;
            }
        }
        Ok(())
    }

    /// Step 4 without the Adam step: actor gradients of
    /// `-mean Q_i(x, .., mu_i(o_i), ..) + action_reg mean(pre^2)` through the *current* online
    /// critic into `self.grads[actor]`; returns the actor loss per agent. Chunked like
    /// [`Maddpg::critic_grads`].
    pub(crate) fn actor_grads(&mut self, batch: &Batch) -> Result<Vec<f32>> {
        let l = &self.layout;
        let (n, d, b, h, prior) = (l.n_agents, l.obs_dim, batch.len(), l.hidden, l.actor_prior);
        let c = l.critic_in();
        let dev = Device::Cpu;
        let actor = Net::from_flat(l, &self.online, 0, &dev)?;
        // The actors follow the first critic of each agent (the first N slices of the stack).
        let critic = Net::from_flat_stack(l, &self.online, ix::CRITIC, n, &dev)?;
        // Rows of critic i's first layer that multiply agent i's own action, then its bias:
        // [N, 2 + 1, H].
        let w1 = l.slice(&self.online, ix::C_W1);
        let b1 = l.slice(&self.online, ix::C_B1);
        let mut w1ab = Vec::with_capacity(n * (ACT_DIM + 1) * h);
        for i in 0..n {
            let start = i * c * h + (n * d + i * ACT_DIM) * h;
            w1ab.extend_from_slice(&w1[start..start + ACT_DIM * h]);
            w1ab.extend_from_slice(&b1[i * h..(i + 1) * h]);
        }
        let w1ab = Tensor::from_vec(w1ab, (n, ACT_DIM + 1, h), &dev)?;
        let w1a_t = w1ab.narrow(1, 0, ACT_DIM)?.t()?;
        let obs_all = Tensor::from_slice(&batch.obs, (n, b, d), &dev)?;
        let x_all = Tensor::from_slice(&batch.x, (b, c), &dev)?;
        self.grads[..l.actor_len].fill(0.0);
        let reg = self.cfg.action_reg as f32;
        let reg_scale = 2.0 * reg / (b * ACT_DIM) as f32;
        let (mut qs, mut ps) = (vec![0f64; n], vec![0f64; n]);
        for k0 in (0..b).step_by(CHUNK_ROWS) {
            let m = CHUNK_ROWS.min(b - k0);
            let obs = obs_all.narrow(1, k0, m)?;
            let afwd = actor.forward(&obs, Act::Identity)?;
            // `pre` is the MLP's output (what the regulariser keeps small); the action adds the
            // fixed prior before the tanh.
            let pre = to_vec(&afwd.out)?;
            let mut mu = pre.clone();
            prior.add_stacked(&batch.obs, d, b, k0, m, &mut mu);
            mu.iter_mut().for_each(|p| *p = p.tanh());
            let mut delta = vec![0f32; n * m * ACT_DIM];
            for i in 0..n {
                let src = &batch.act[(i * b + k0) * ACT_DIM..(i * b + k0 + m) * ACT_DIM];
                let dst = i * m * ACT_DIM..(i + 1) * m * ACT_DIM;
                for ((dl, &mu), &a) in delta[dst.clone()].iter_mut().zip(&mu[dst]).zip(src) {
                    *dl = mu - a;
                }
            }
            let delta = Tensor::from_vec(delta, (n, m, ACT_DIM), &dev)?;
            let x = x_all.narrow(0, k0, m)?.unsqueeze(0)?.broadcast_as((n, m, c))?;
            // Q_i on x with a_i replaced by mu_i: relu(x W1 + (mu_i - a_i) W1[a_i rows] + b1),
            // so the N modified joint inputs are never built.
            let hc1 = rank_k_bias_relu(x.matmul(&critic.w[0])?, &delta, &w1ab)?;
            let hc2 = bias_act(hc1.matmul(&critic.w[1])?, &critic.b[1], Act::Relu)?;
            let qa = to_vec(&bias_act(hc2.matmul(&critic.w[2])?, &critic.b[2], Act::Identity)?)?;
            // dL/dQ = -1/B; back through the critic to mu_i only (no critic parameter grads).
            let dqa = Tensor::full(-1.0 / b as f32, (n, m, 1), &dev)?;
            let dz2 = out_bwd_mask(&dqa, &critic.w[2], &hc2)?;
            let dz1 = relu_bwd(dz2.matmul(&critic.w[1].t()?)?, &hc1)?;
            let dmu = to_vec(&dz1.matmul(&w1a_t)?)?;
            let mut dpre = vec![0f32; n * m * ACT_DIM];
            for i in 0..n {
                qs[i] += qa[i * m..(i + 1) * m].iter().map(|&q| q as f64).sum::<f64>();
                for j in i * m * ACT_DIM..(i + 1) * m * ACT_DIM {
                    dpre[j] = dmu[j] * (1.0 - mu[j] * mu[j]) + reg_scale * pre[j];
                    ps[i] += pre[j] as f64 * pre[j] as f64;
                }
            }
            let dpre = Tensor::from_vec(dpre, (n, m, ACT_DIM), &dev)?;
            let grads = actor.backward_params(&obs, &afwd, &dpre)?;
            self.accumulate(0, &grads)?;
        }
        let actor_loss: Vec<f32> =
            (0..n).map(|i| (-qs[i] / b as f64 + reg as f64 * ps[i] / (b * ACT_DIM) as f64) as f32).collect();
        if let Some(i) = actor_loss.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { what: "actor loss".into(), agent: i, update: self.updates });
        }
        Ok(actor_loss)
    }
}

/// TD3's target policy smoothing: `a <- clip(a + clip(N(0, std^2), -c, c), -1, 1)` for every
/// action float, drawn in order from `rng`.
fn smooth_target_actions(actions: &mut [f32], std: f32, clip: f32, rng: &mut ChaCha8Rng) {
    for pair in actions.chunks_mut(2) {
        let (z0, z1) = standard_normal_pair(rng);
        for (a, z) in pair.iter_mut().zip([z0, z1]) {
            *a = (*a + (std * z as f32).clamp(-clip, clip)).clamp(-1.0, 1.0);
        }
    }
}

/// `target <- target + tau * (online - target)`, i.e. `(1 - tau) target + tau online`
/// (the same expression as PyTorch's `lerp_(online, tau)`).
pub fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    for (t, &s) in target.iter_mut().zip(online) {
        *t += tau * (s - *t);
    }
}

#[cfg(test)]
#[path = "learner_tests.rs"]
mod tests;
