//! `Mappo`: the shared actor, the centralized value, their Adam state, and one PPO iteration
//! (collect a rollout on the batched world, GAE, minibatch epochs of clipped updates).

use candle_core::{Device, Tensor};
use chrono_env::{BatchEnv, BatchRollout, ACT_DIM};
use chrono_nn::{Act, AdamHyper, AdamState, ParamLayout, StackedMlp, CHUNK_ROWS};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::actor::{joint_rows, GaussianActor};
use crate::config::{MappoConfig, ValueNorm};
use crate::deal::{deal, thread_count};
use crate::error::{Error, Result};
use crate::gae::gae;
use crate::layout::{actor_in, ix, layout};
use crate::losses::{gaussian_entropy, surrogate, value_loss};
use crate::normalize::{ObsNorm, RunningStats};
use crate::rollout::{Collector, Record, RolloutBuffer};

// `MappoConfig::init` lives beside what it builds, so the config does not import the learner.
impl MappoConfig {
    /// Validate, then build a learner for `n_agents` agents with `obs_dim` observation floats
    /// each, drawing every initial weight from `rng` (sorted parameter-name order).
    pub fn init(&self, n_agents: usize, obs_dim: usize, rng: &mut ChaCha8Rng) -> Result<Mappo> {
        self.validate()?;
        Mappo::new(self.clone(), n_agents, obs_dim, rng)
    }
}

/// What one iteration did and measured.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IterStats {
    /// Env steps collected (world steps).
    pub env_steps: u64,
    /// Team returns of the episodes that ended in the rollout.
    pub episode_returns: Vec<f64>,
    /// Minibatch updates done.
    pub updates: u64,
    /// Mean clipped-surrogate loss over the iteration's minibatches (without the entropy term).
    pub policy_loss: f64,
    /// Mean value loss (clipped, halved squared error; in normalized units with
    /// `mappo.value-norm`).
    pub value_loss: f64,
    /// Entropy of the action distribution after the iteration (per agent).
    pub entropy: f64,
    /// Mean of `(r - 1) - ln r` over the last epoch's rows (the k3 estimator of KL(old || new)).
    pub approx_kl: f64,
    /// Fraction of the last epoch's rows whose ratio was clipped.
    pub clip_fraction: f64,
}

impl IterStats {
    /// Mean team return of the episodes that ended in the rollout (`None` if none did).
    pub fn mean_return(&self) -> Option<f64> {
        (!self.episode_returns.is_empty())
            .then(|| self.episode_returns.iter().sum::<f64>() / self.episode_returns.len() as f64)
    }
}

/// MAPPO for `N` agents. Plain data: `Clone` is a deep copy.
#[derive(Debug, Clone)]
pub struct Mappo {
    cfg: MappoConfig,
    layout: ParamLayout,
    params: Vec<f32>,
    adam: AdamState,
    grads: Vec<f32>,
    iterations: u64,
    updates: u64,
    lr_scale: f64,
    actor_updates: bool,
    /// `mappo.obs-norm`'s normalizer (statistics of the joint observation's features).
    obs_norm: Option<ObsNorm>,
    /// `mappo.value-norm`'s statistics of each value head's returns.
    value_stats: Option<RunningStats>,
}

/// The normalizations' statistics of a learner, as saved with it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NormStats {
    /// Of the joint observation's `N * d` features (`mappo.obs-norm`).
    pub obs: Option<RunningStats>,
    /// Of each of the `N` value heads' returns (`mappo.value-norm`).
    pub value: Option<RunningStats>,
}

/// Rows of a rollout's advantages, returns and old values, indexed as [`RolloutBuffer`]'s
/// per-agent arrays; the returns and old values in the units the value predicts (normalized
/// with `mappo.value-norm`), and the value clip of each head in the same units.
struct Targets {
    adv: Vec<f32>,
    ret: Vec<f32>,
    v_old: Vec<f32>,
    clip: Vec<f64>,
}

/// What every chunk of a minibatch reads.
struct ChunkCtx<'a> {
    buf: &'a RolloutBuffer,
    tg: &'a Targets,
    actor: &'a StackedMlp,
    value: &'a StackedMlp,
    log_std: &'a [f32],
    /// Advantage normalization: `(adv - shift) * inv`.
    shift: f64,
    inv: f64,
    /// `1 / rows` of the minibatch.
    scale: f64,
}

/// One chunk's gradients and each row's contributions, summed by the caller in row order.
#[derive(Default)]
struct ChunkOut {
    /// The actor's parameter gradients, its six tensors flat in spec order (none while the
    /// actor is held). Flattened in the chunk, on its thread: copying them out of candle's
    /// tensors was the largest part of the serial sum.
    actor: Option<Vec<f32>>,
    /// The value's (always there once the chunk is computed).
    value: Option<Vec<f32>>,
    /// Per actor row: its loss term, its KL term, and its log-std gradient unless clipped.
    rows_actor: Vec<(f64, f64, Option<[f64; ACT_DIM]>)>,
    /// Rows whose ratio left the clip range.
    clipped: u64,
    /// Per value row: its loss term.
    rows_value: Vec<f64>,
}

/// Per-minibatch sums for [`IterStats`].
#[derive(Default)]
struct Sums {
    policy: f64,
    value: f64,
    kl: f64,
    clipped: u64,
    rows: u64,
}

impl Mappo {
    pub(crate) fn new(cfg: MappoConfig, n_agents: usize, obs_dim: usize, rng: &mut ChaCha8Rng) -> Result<Self> {
        let layout = layout(n_agents, obs_dim, cfg.hidden);
        let mut params = layout.init(rng);
        let out_w = &layout.specs[ix::ACTOR + 5];
        let out_b = &layout.specs[ix::ACTOR + 4];
        for s in [out_w, out_b] {
            params[s.offset..s.offset + s.len].iter_mut().for_each(|w| *w *= cfg.actor_output_scale as f32);
        }
        let ls = &layout.specs[ix::LOG_STD];
        params[ls.offset..ls.offset + ls.len].fill(cfg.log_std_init as f32);
        let stats = NormStats {
            obs: cfg.obs_norm.then(|| RunningStats::new(n_agents * obs_dim)),
            value: (cfg.value_norm != ValueNorm::Off).then(|| RunningStats::new(n_agents)),
        };
        Self::from_parts(cfg, n_agents, obs_dim, params, None, 0, 0, stats)
    }

    #[allow(clippy::too_many_arguments)] // each argument is one saved part of the learner
    pub(crate) fn from_parts(
        cfg: MappoConfig,
        n_agents: usize,
        obs_dim: usize,
        params: Vec<f32>,
        adam: Option<AdamState>,
        iterations: u64,
        updates: u64,
        stats: NormStats,
    ) -> Result<Self> {
        if n_agents == 0 || obs_dim == 0 {
            return Err(Error::Mismatch {
                what: "learner (n_agents, obs_dim)",
                expected: "both >= 1".into(),
                got: format!("({n_agents}, {obs_dim})"),
            });
        }
        let layout = layout(n_agents, obs_dim, cfg.hidden);
        let len = layout.total_len;
        if params.len() != len {
            return Err(Error::Mismatch {
                what: "parameters",
                expected: len.to_string(),
                got: params.len().to_string(),
            });
        }
        let adam = adam.unwrap_or_else(|| AdamState::new(len));
        if adam.m.len() != len || adam.v.len() != len {
            return Err(Error::Mismatch {
                what: "Adam moments",
                expected: len.to_string(),
                got: adam.m.len().to_string(),
            });
        }
        let dims =
            [("observation statistics", &stats.obs, n_agents * obs_dim), ("value statistics", &stats.value, n_agents)];
        for (what, st, dim) in dims {
            if let Some(st) = st {
                if st.mean.len() != dim || st.m2.len() != dim {
                    return Err(Error::Mismatch { what, expected: dim.to_string(), got: st.mean.len().to_string() });
                }
            }
        }
        let obs_norm = stats.obs.map(|st| ObsNorm::new(st, cfg.obs_clip));
        Ok(Mappo {
            obs_norm,
            value_stats: stats.value,
            cfg,
            layout,
            params,
            adam,
            grads: vec![0.0; len],
            iterations,
            updates,
            lr_scale: 1.0,
            actor_updates: true,
        })
    }

    /// The configuration this learner was built with.
    pub fn config(&self) -> &MappoConfig {
        &self.cfg
    }
    /// Parameter names, shapes and offsets.
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }
    /// All parameters, flat, in sorted name order (Reptile's theta / phi).
    pub fn params(&self) -> &[f32] {
        &self.params
    }
    /// Mutable view of [`Mappo::params`] (the Adam state is untouched).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    /// The normalizations' statistics (each `None` when its key is off).
    pub fn norm_stats(&self) -> NormStats {
        NormStats { obs: self.obs_norm.as_ref().map(|n| n.stats.clone()), value: self.value_stats.clone() }
    }
    /// Adam state (moments and step count).
    pub fn adam(&self) -> &AdamState {
        &self.adam
    }
    /// Zero the Adam moments and step count.
    pub fn reset_optimizer(&mut self) {
        self.adam = AdamState::new(self.layout.total_len);
    }
    /// PPO iterations done.
    pub fn iterations(&self) -> u64 {
        self.iterations
    }
    /// Minibatch updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.layout.n_agents
    }
    /// Observation floats per agent.
    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }
    /// Scale both learning rates by `scale` from the next update on (see
    /// [`MappoConfig::lr_scale`]); the configured rates are unchanged. Not saved.
    pub fn set_lr_scale(&mut self, scale: f64) {
        self.lr_scale = scale;
    }
    /// Set every action component's log standard deviation to `log_std` (the exploration of
    /// the sampled actions; the deterministic actor, its mean, is unchanged). The Adam moments
    /// of the log-std are left as they are.
    pub fn set_log_std(&mut self, log_std: f32) {
        let s = &self.layout.specs[ix::LOG_STD];
        self.params[s.offset..s.offset + s.len].fill(log_std);
    }
    /// Update the actor (and its log-std) from the next update on, or hold it and update only
    /// the value (a value warm-up: a pre-trained value fit to other tasks first learns this
    /// one's returns, so that its advantages do not move a good actor the wrong way). A held
    /// actor's parameters and Adam moments are untouched. Default on; not saved.
    pub fn set_actor_updates(&mut self, on: bool) {
        self.actor_updates = on;
    }

    /// The actor, sampling (`deterministic = false`) or acting with its mean; it normalizes
    /// its observations with this learner's statistics, frozen (only [`Mappo::iterate`]'s
    /// rollouts update them).
    pub fn actor(&self, deterministic: bool) -> Result<GaussianActor> {
        GaussianActor::new(&self.layout, &self.params, self.obs_norm.clone(), deterministic)
    }

    /// Values `V_i(s)` of joint observations `joint` (`rows` rows of `N * d`, as the worlds
    /// give them), `[rows, N]`, in return units.
    pub fn values(&self, joint: &[f32]) -> Result<Vec<f32>> {
        let mut v = match &self.obs_norm {
            Some(norm) => {
                let mut x = joint.to_vec();
                norm.apply(&mut x);
                self.value_outputs(&x)?
            }
            None => self.value_outputs(joint)?,
        };
        self.denormalize(&mut v);
        Ok(v)
    }

    /// With `mappo.value-norm`, the value's outputs `[rows, N]` to return units: `v * std_i +
    /// mean_i` by the statistics the value was last fit to.
    fn denormalize(&self, v: &mut [f32]) {
        if let Some(st) = &self.value_stats {
            let n = self.layout.n_agents;
            for row in v.chunks_exact_mut(n) {
                for (i, x) in row.iter_mut().enumerate() {
                    *x = (*x as f64 * st.std(i) + st.mean[i]) as f32;
                }
            }
        }
    }

    /// The value network's outputs on already normalized inputs, `[rows, N]`.
    fn value_outputs(&self, joint: &[f32]) -> Result<Vec<f32>> {
        let nd = self.layout.n_agents * self.layout.obs_dim;
        let rows = joint.len() / nd;
        let dev = Device::Cpu;
        let net = StackedMlp::from_flat_stack(&self.layout, &self.params, ix::VALUE, 1, &dev)?;
        let chunks: Vec<&[f32]> = joint[..rows * nd].chunks(4 * CHUNK_ROWS * nd).collect();
        let parts = deal(thread_count(self.cfg.threads), &chunks, |x: &&[f32]| -> Result<Vec<f32>> {
            let x = Tensor::from_slice(x, (1, x.len() / nd, nd), &dev)?;
            Ok(net.forward(&x, Act::Identity)?.out.flatten_all()?.to_vec1::<f32>()?)
        })?;
        Ok(parts.concat())
    }

    fn check_env(&self, env: &BatchEnv) -> Result<()> {
        let (n, ne) = (env.n_agents(), env.n_envs());
        if n != self.layout.n_agents || env.obs_dim() != self.layout.obs_dim {
            return Err(Error::Mismatch {
                what: "batched env (agents, obs floats) vs learner",
                expected: format!("({}, {})", self.layout.n_agents, self.layout.obs_dim),
                got: format!("({n}, {})", env.obs_dim()),
            });
        }
        if ne != self.cfg.envs {
            return Err(Error::Mismatch {
                what: "batched env worlds (mappo.envs)",
                expected: self.cfg.envs.to_string(),
                got: ne.to_string(),
            });
        }
        Ok(())
    }

    /// One PPO iteration: `rollout-steps` batched steps of `env` through `ro` (continuing where
    /// the worlds are; the env must keep its final observations), actions drawn from
    /// `policy_rng`; then `epochs` passes of `minibatches` clipped updates in an order drawn
    /// from `minibatch_rng`.
    pub fn iterate(
        &mut self,
        env: &mut BatchEnv,
        ro: &mut BatchRollout,
        policy_rng: &mut ChaCha8Rng,
        minibatch_rng: &mut ChaCha8Rng,
    ) -> Result<IterStats> {
        self.check_env(env)?;
        let (n, d, ne, t_len) = (self.layout.n_agents, self.layout.obs_dim, self.cfg.envs, self.cfg.rollout_steps);
        let mut actor = self.actor(false)?;
        // The rollout's observations update the statistics as they come (Stable-Baselines3's
        // `VecNormalize`), so the first rollout is already normalized by its own first step.
        actor.learn_norm = true;
        actor.threads = thread_count(self.cfg.threads);
        let mut col = Collector { actor, buf: RolloutBuffer::new(n, d, ne, t_len, self.cfg.reward) };
        col.buf.clear();
        let ro_stats = ro.run(env, t_len, &mut col, &mut Record, policy_rng);
        if let Some(e) = col.actor.fault.take() {
            return Err(e);
        }
        if self.obs_norm.is_some() {
            self.obs_norm = col.actor.norm.take();
        }
        let buf = col.buf;
        // The state after the rollout's last step, when the episodes did not end there.
        let mut last_x = vec![0f32; ne * n * d];
        joint_rows(env.obs(), ne, n * d, &mut last_x);
        let targets = self.targets(&buf, &last_x)?;
        let targets = self.fit_value_norm(targets)?;
        let mut sums = Sums::default();
        let steps = t_len * ne;
        let mut order: Vec<u32> = (0..steps as u32).collect();
        let mb = steps.div_ceil(self.cfg.minibatches);
        let updates0 = self.updates;
        for epoch in 0..self.cfg.epochs {
            shuffle(&mut order, minibatch_rng);
            let last_epoch = epoch + 1 == self.cfg.epochs;
            for chunk in order.chunks(mb) {
                let s = self.minibatch(&buf, &targets, chunk)?;
                sums.policy += s.policy;
                sums.value += s.value;
                if last_epoch {
                    sums.kl += s.kl;
                    sums.clipped += s.clipped;
                    sums.rows += s.rows;
                }
            }
        }
        self.iterations += 1;
        let updates = self.updates - updates0;
        let ls = &self.layout.specs[ix::LOG_STD];
        Ok(IterStats {
            env_steps: ro_stats.env_steps,
            episode_returns: ro_stats.episode_returns,
            updates,
            policy_loss: sums.policy / updates as f64,
            value_loss: sums.value / updates as f64,
            entropy: gaussian_entropy(&self.params[ls.offset..ls.offset + ls.len]),
            approx_kl: sums.kl / sums.rows.max(1) as f64,
            clip_fraction: sums.clipped as f64 / sums.rows.max(1) as f64,
        })
    }

    /// Old values, GAE advantages and returns of a rollout, in return units. The stored
    /// value inputs are already normalized (as the actor saw them); the final and last
    /// observations are the worlds' own and are normalized by the statistics after the rollout.
    fn targets(&self, buf: &RolloutBuffer, last_x: &[f32]) -> Result<Targets> {
        let (n, ne, t_len) = (buf.n, buf.envs, buf.t);
        let k = ne * n;
        let mut v_old = self.value_outputs(&buf.value_x)?;
        self.denormalize(&mut v_old);
        let v_final = self.values(&buf.final_x)?;
        let v_last = self.values(last_x)?;
        let mut next = vec![0f32; t_len * k];
        for t in 0..t_len {
            let dst = &mut next[t * k..(t + 1) * k];
            if let Some(j) = buf.final_t.iter().position(|&ft| ft == t) {
                dst.copy_from_slice(&v_final[j * k..(j + 1) * k]);
            } else if t + 1 < t_len {
                dst.copy_from_slice(&v_old[(t + 1) * k..(t + 2) * k]);
            } else {
                dst.copy_from_slice(&v_last);
            }
        }
        let mut adv = vec![0f32; t_len * k];
        gae(&buf.rewards, &v_old, &next, &buf.ends, self.cfg.gamma, self.cfg.gae_lambda, &mut adv);
        let ret = adv.iter().zip(&v_old).map(|(a, v)| a + v).collect();
        Ok(Targets { adv, ret, v_old, clip: vec![self.cfg.value_clip; n] })
    }

    /// With `mappo.value-norm`: merge the rollout's returns into each head's statistics
    /// (PopArt: rescale the value's output layer so that its de-normalized outputs do not
    /// move), then express the returns, the old values and the value clip in the new
    /// normalized units. Without it, the targets as they are.
    fn fit_value_norm(&mut self, mut tg: Targets) -> Result<Targets> {
        let Some(st) = &mut self.value_stats else {
            return Ok(tg);
        };
        let n = self.layout.n_agents;
        let old = st.clone();
        st.merge_rows(&tg.ret);
        let new = st.clone();
        if !(0..n).all(|i| new.mean[i].is_finite() && new.m2[i].is_finite()) {
            return Err(Error::NonFinite { what: "value statistics", update: self.updates });
        }
        if self.cfg.value_norm == ValueNorm::Popart {
            // Output i: v_i = w_i . h + b_i predicted (R - mu_i) / s_i; after the move it must
            // predict the same R under (mu'_i, s'_i): w'_i = w_i s_i / s'_i, b'_i = (s_i b_i +
            // mu_i - mu'_i) / s'_i.
            let (b, w) = (&self.layout.specs[ix::VALUE + 4], &self.layout.specs[ix::VALUE + 5]);
            let (b_at, w_at, w_len) = (b.offset, w.offset, w.len);
            for i in 0..n {
                let (s, s2) = (old.std(i), new.std(i));
                let bi = &mut self.params[b_at + i];
                *bi = ((s * *bi as f64 + old.mean[i] - new.mean[i]) / s2) as f32;
                for x in self.params[w_at..w_at + w_len].iter_mut().skip(i).step_by(n) {
                    *x = (*x as f64 * s / s2) as f32;
                }
            }
        }
        let norm = |v: &mut [f32]| {
            for row in v.chunks_exact_mut(n) {
                for (i, x) in row.iter_mut().enumerate() {
                    *x = ((*x as f64 - new.mean[i]) / new.std(i)) as f32;
                }
            }
        };
        norm(&mut tg.ret);
        norm(&mut tg.v_old);
        tg.clip = (0..n).map(|i| self.cfg.value_clip / new.std(i)).collect();
        Ok(tg)
    }

    /// One clipped update of the actor and the value on the world-steps `idx` (all their
    /// agents), processed in chunks whose gradients are summed.
    fn minibatch(&mut self, buf: &RolloutBuffer, tg: &Targets, idx: &[u32]) -> Result<Sums> {
        let n = buf.n;
        let rows = idx.len() * n;
        let dev = Device::Cpu;
        // Advantage normalization over the minibatch's rows.
        let (mut mean, mut sq) = (0f64, 0f64);
        for &w in idx {
            for &a in &tg.adv[w as usize * n..(w as usize + 1) * n] {
                mean += a as f64;
                sq += a as f64 * a as f64;
            }
        }
        mean /= rows as f64;
        let std = (sq / rows as f64 - mean * mean).max(0.0).sqrt();
        let (shift, inv) = if self.cfg.normalize_advantages { (mean, 1.0 / (std + 1e-8)) } else { (0.0, 1.0) };
        let actor = StackedMlp::from_flat_stack(&self.layout, &self.params, ix::ACTOR, 1, &dev)?;
        let value = StackedMlp::from_flat_stack(&self.layout, &self.params, ix::VALUE, 1, &dev)?;
        let ls_at = self.layout.specs[ix::LOG_STD].offset;
        let log_std: Vec<f32> = self.params[ls_at..ls_at + ACT_DIM].to_vec();
        self.grads.fill(0.0);
        let mut dls = [0f64; ACT_DIM];
        let mut s = Sums::default();
        let scale = 1.0 / rows as f64;
        let ctx = ChunkCtx { buf, tg, actor: &actor, value: &value, log_std: &log_std, shift, inv, scale };
        // The chunks are fixed by CHUNK_ROWS whatever the thread count, each is computed alone,
        // and everything they give is summed here in chunk order and, within a chunk, row by
        // row as one thread would: the same bits for any `mappo.threads`.
        let parts: Vec<&[u32]> = idx.chunks(CHUNK_ROWS).collect();
        for out in deal(thread_count(self.cfg.threads), &parts, |p| self.chunk_grads(&ctx, p))? {
            if let Some(g) = &out.actor {
                self.accumulate(ix::ACTOR, g)?;
            }
            if let Some(g) = &out.value {
                self.accumulate(ix::VALUE, g)?;
            }
            for (l, kl, d) in &out.rows_actor {
                s.policy += l;
                s.kl += kl;
                if let Some(d) = d {
                    for (acc, x) in dls.iter_mut().zip(d) {
                        *acc += x;
                    }
                }
            }
            s.clipped += out.clipped;
            s.rows += out.rows_actor.len() as u64;
            for l in &out.rows_value {
                s.value += l;
            }
        }
        if !s.policy.is_finite() {
            return Err(Error::NonFinite { what: "policy loss", update: self.updates });
        }
        if !s.value.is_finite() {
            return Err(Error::NonFinite { what: "value loss", update: self.updates });
        }
        // The entropy bonus -c H: dH/dlog_std = 1 per component.
        for (c, g) in dls.iter().enumerate() {
            self.grads[ls_at + c] = (g - self.cfg.entropy_coef) as f32;
        }
        let t = self.adam.step + 1;
        let specs = self.layout.specs.len();
        let nets = [(ix::ACTOR..ix::VALUE, self.cfg.actor_lr), (ix::VALUE..specs, self.cfg.value_lr)];
        let held = usize::from(!self.actor_updates);
        for (range, lr) in nets.into_iter().skip(held) {
            let lo = self.layout.specs[range.start].offset;
            let last = &self.layout.specs[range.end - 1];
            clip_global_norm(&mut self.grads[lo..last.offset + last.len], self.cfg.max_grad_norm);
            let hp = AdamHyper {
                lr: lr * self.lr_scale,
                beta1: self.cfg.adam_beta1,
                beta2: self.cfg.adam_beta2,
                eps: self.cfg.adam_eps,
                max_norm: 0.0,
            };
            self.adam.step_tensors(&self.layout, range, &mut self.params, &mut self.grads, hp, t, self.updates)?;
        }
        self.adam.step = t;
        self.updates += 1;
        Ok(s)
    }

    /// One chunk of a minibatch: the actor's and the value's parameter gradients on the
    /// world-steps `part` (all their agents), and each row's contributions to the sums.
    fn chunk_grads(&self, ctx: &ChunkCtx<'_>, part: &[u32]) -> Result<ChunkOut> {
        let (buf, tg) = (ctx.buf, ctx.tg);
        let (n, d) = (buf.n, buf.d);
        let (a_in, nd) = (actor_in(n, d), n * d);
        let dev = Device::Cpu;
        let m = part.len();
        let mut xv = Vec::with_capacity(m * nd);
        for &w in part {
            let w = w as usize;
            xv.extend_from_slice(&buf.value_x[w * nd..(w + 1) * nd]);
        }
        let mut out = ChunkOut::default();
        if self.actor_updates {
            // Actor rows of these world-steps: (w, i) for every agent.
            let mut xa = Vec::with_capacity(m * n * a_in);
            for &w in part {
                let w = w as usize;
                xa.extend_from_slice(&buf.actor_x[w * n * a_in..(w + 1) * n * a_in]);
            }
            let x = Tensor::from_slice(&xa, (1, m * n, a_in), &dev)?;
            let f = ctx.actor.forward(&x, Act::Identity)?;
            let mu = f.out.flatten_all()?.to_vec1::<f32>()?;
            let mut dmu = vec![0f32; m * n * ACT_DIM];
            for (j, &w) in part.iter().enumerate() {
                for i in 0..n {
                    let (r, q) = (w as usize * n + i, j * n + i);
                    let a = &buf.actions[r * ACT_DIM..(r + 1) * ACT_DIM];
                    let adv = ((tg.adv[r] as f64 - ctx.shift) * ctx.inv) as f32;
                    let mut dls = [0f64; ACT_DIM];
                    let sur = surrogate(
                        a,
                        &mu[q * ACT_DIM..(q + 1) * ACT_DIM],
                        ctx.log_std,
                        buf.logp[r],
                        adv,
                        self.cfg.clip,
                        ctx.scale,
                        &mut dmu[q * ACT_DIM..(q + 1) * ACT_DIM],
                        &mut dls,
                    );
                    let kl = (sur.ratio - 1.0) - sur.ratio.ln();
                    out.rows_actor.push((sur.loss * ctx.scale, kl, (!sur.clipped).then_some(dls)));
                    out.clipped += ((sur.ratio - 1.0).abs() > self.cfg.clip) as u64;
                }
            }
            let g = ctx.actor.backward_params(&x, &f, &Tensor::from_vec(dmu, (1, m * n, ACT_DIM), &dev)?)?;
            out.actor = Some(flat(&g)?);
        }
        // The value on the same world-steps: one output per agent.
        let x = Tensor::from_slice(&xv, (1, m, nd), &dev)?;
        let f = ctx.value.forward(&x, Act::Identity)?;
        let v = f.out.flatten_all()?.to_vec1::<f32>()?;
        let mut dv = vec![0f32; m * n];
        for (j, &w) in part.iter().enumerate() {
            for i in 0..n {
                let r = w as usize * n + i;
                let (l, g) = value_loss(v[j * n + i], tg.v_old[r], tg.ret[r], tg.clip[i]);
                out.rows_value.push(l * ctx.scale);
                dv[j * n + i] = (g * ctx.scale) as f32;
            }
        }
        out.value = Some(flat(&ctx.value.backward_params(&x, &f, &Tensor::from_vec(dv, (1, m, n), &dev)?)?)?);
        Ok(out)
    }

    /// Add the flat gradients ([`flat`]) of the MLP whose first spec is `first` into its slice
    /// of `self.grads`.
    fn accumulate(&mut self, first: usize, grads: &[f32]) -> Result<()> {
        let (lo, last) = (self.layout.specs[first].offset, &self.layout.specs[first + 5]);
        let len = last.offset + last.len - lo;
        if grads.len() != len {
            return Err(Error::Mismatch {
                what: "gradient tensors",
                expected: len.to_string(),
                got: grads.len().to_string(),
            });
        }
        for (dst, x) in self.grads[lo..lo + len].iter_mut().zip(grads) {
            *dst += x;
        }
        Ok(())
    }
}

/// A network's six parameter gradients (`StackedMlp::backward_params`' spec order) as one
/// flat vector, the layout of its slice of the parameters.
fn flat(grads: &[Tensor; 6]) -> Result<Vec<f32>> {
    let mut v = Vec::with_capacity(grads.iter().map(|g| g.elem_count()).sum());
    for g in grads {
        v.extend(g.flatten_all()?.to_vec1::<f32>()?);
    }
    Ok(v)
}

/// Rescale `g` to L2 norm at most `max_norm` (one norm over all of it, as PyTorch's
/// `clip_grad_norm_`); 0 disables. A non-finite norm is left for Adam's check to name.
fn clip_global_norm(g: &mut [f32], max_norm: f64) {
    if max_norm <= 0.0 {
        return;
    }
    let norm = g.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt();
    if norm.is_finite() && norm > max_norm {
        let k = (max_norm / norm) as f32;
        g.iter_mut().for_each(|x| *x *= k);
    }
}

/// Fisher-Yates shuffle drawing from `rng` (one `random_range` per position, last to first).
fn shuffle(v: &mut [u32], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn joint_rows_of(seed: u64, rows: usize, nd: usize) -> Vec<f32> {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        (0..rows * nd).map(|_| r.random_range(-2.0f32..2.0)).collect()
    }

    /// PopArt's rescale keeps every de-normalized value output where it was (to f32 rounding)
    /// while the statistics move a long way; `running` lets them move with the statistics.
    #[test]
    fn popart_preserves_the_values_and_running_does_not() {
        let (n, d) = (3, 5);
        let x = joint_rows_of(1, 40, n * d);
        for (mode, preserved) in [(ValueNorm::Popart, true), (ValueNorm::Running, false)] {
            let cfg = MappoConfig { hidden: 8, value_norm: mode, value_clip: 4.0, ..Default::default() };
            let mut m = cfg.init(n, d, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
            let before = m.values(&x).unwrap();
            // Returns around -40 with spread 10, per head.
            let ret: Vec<f32> = (0..60 * n).map(|k| -40.0 + 10.0 * ((k % 7) as f32 - 3.0) + k as f32 % 3.0).collect();
            let tg = Targets { adv: vec![0.0; ret.len()], v_old: ret.clone(), ret, clip: vec![4.0; n] };
            let tg = m.fit_value_norm(tg).unwrap();
            let after = m.values(&x).unwrap();
            let st = m.norm_stats().value.unwrap();
            assert_eq!(st.count, 60);
            assert!(st.mean[0] < -30.0 && st.std(0) > 5.0, "{st:?}");
            let moved = before.iter().zip(&after).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
            if preserved {
                assert!(moved < 1e-4, "{mode:?} moved a value by {moved}");
            } else {
                assert!(moved > 10.0, "{mode:?} should move the values with the statistics, moved {moved}");
            }
            // The targets are in normalized units, the clip too.
            let mean_t = tg.ret.iter().map(|&r| r as f64).sum::<f64>() / tg.ret.len() as f64;
            assert!(mean_t.abs() < 1e-5, "{mean_t}");
            assert!((tg.clip[0] - 4.0 / st.std(0)).abs() < 1e-12);
        }
    }

    /// Value normalization off: the targets are passed through untouched, clip included.
    #[test]
    fn without_value_norm_the_targets_are_untouched() {
        let cfg = MappoConfig { hidden: 8, ..Default::default() };
        let mut m = cfg.init(2, 3, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        let tg =
            Targets { adv: vec![1.0; 4], ret: vec![-3.0, 2.0, 5.0, 7.0], v_old: vec![0.5; 4], clip: vec![10.0; 2] };
        let out = m.fit_value_norm(tg).unwrap();
        assert_eq!((out.ret, out.v_old, out.clip), (vec![-3.0, 2.0, 5.0, 7.0], vec![0.5; 4], vec![10.0; 2]));
        assert_eq!(m.norm_stats(), NormStats::default());
    }

    /// With obs-norm, `values` normalizes the worlds' observations with the learner's
    /// statistics: the same rows normalized by hand give the network's outputs.
    #[test]
    fn values_normalize_raw_observations() {
        let (n, d) = (2, 4);
        let cfg = MappoConfig { hidden: 8, obs_norm: true, ..Default::default() };
        let mut m = cfg.init(n, d, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
        let seen: Vec<f32> = joint_rows_of(5, 30, n * d).iter().map(|x| 3.0 * x + 1.0).collect();
        m.obs_norm.as_mut().unwrap().update(&seen);
        let x = joint_rows_of(6, 5, n * d);
        let mut xn = x.clone();
        m.obs_norm.as_ref().unwrap().apply(&mut xn);
        assert_ne!(x, xn);
        assert_eq!(m.values(&x).unwrap(), m.value_outputs(&xn).unwrap());
    }
}
