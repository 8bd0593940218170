//! One MADDPG update written the plain candle-nn way, for comparison with chrono's
//! `maddpg_update` bench (same N=3, obs 17, hidden 64, batch sizes, one thread): per-agent
//! `candle_nn::Linear` layers, autograd (`backward()`), `candle_nn::AdamW` with weight decay 0,
//! soft target updates. The same steps as `Maddpg::update` (critic TD step on
//! `r + gamma Q'(x', mu'(o'))`, actor step through the updated critic with the `1e-3 mean(pre^2)`
//! regulariser, both targets moved by tau) without per-tensor gradient clipping, which candle-nn
//! has no optimiser for. docs/maddpg-notes.md, "candle-nn: the test reference, not the training path".
//!
//! Run: `cargo bench -p chrono-maddpg --bench candle_nn_update` beside
//! `cargo bench -p chrono-maddpg --bench maddpg_update -- n3_obs17`.

use std::hint::black_box;

#[path = "one_thread.rs"]
mod one_thread;

use candle_core::{DType, Device, Result, Tensor, Var, D};
use candle_nn::{AdamW, Linear, Module, Optimizer, ParamsAdamW};
use criterion::{BenchmarkId, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 3;
const OBS: usize = 17;
const HIDDEN: usize = 64;
const ACT: usize = 2;
/// chrono's defaults (`MaddpgConfig`): openai/maddpg's.
const GAMMA: f64 = 0.95;
const TAU: f64 = 0.01;
const LR: f64 = 1e-2;
const ACTION_REG: f64 = 1e-3;

/// A `D -> H -> H -> out` ReLU MLP of `Linear` layers whose weights are autograd variables,
/// initialised from a seeded `ChaCha8Rng` (PyTorch's `nn.Linear` bounds, as chrono's).
struct Mlp {
    vars: Vec<Var>,
}

impl Mlp {
    fn new(dims: [usize; 4], rng: &mut ChaCha8Rng) -> Result<Self> {
        let mut vars = Vec::new();
        for l in 0..3 {
            let (fan_in, out) = (dims[l], dims[l + 1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let mut u = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-bound..bound)).collect() };
            vars.push(Var::from_vec(u(out * fan_in), (out, fan_in), &Device::Cpu)?);
            vars.push(Var::from_vec(u(out), out, &Device::Cpu)?);
        }
        Ok(Self { vars })
    }

    fn copy(&self) -> Result<Self> {
        Ok(Self { vars: self.vars.iter().map(|v| Var::from_tensor(&v.as_tensor().copy()?)).collect::<Result<_>>()? })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let layer = |l: usize| {
            Linear::new(self.vars[2 * l].as_tensor().clone(), Some(self.vars[2 * l + 1].as_tensor().clone()))
        };
        let h1 = layer(0).forward(x)?.relu()?;
        let h2 = layer(1).forward(&h1)?.relu()?;
        layer(2).forward(&h2)
    }

    /// `t <- (1 - tau) t + tau s`.
    fn soft_update_from(&self, online: &Mlp) -> Result<()> {
        for (t, s) in self.vars.iter().zip(&online.vars) {
            t.set(&((t.as_tensor() * (1.0 - TAU))? + (s.as_tensor() * TAU)?)?)?;
        }
        Ok(())
    }
}

struct Agent {
    actor: Mlp,
    critic: Mlp,
    target_actor: Mlp,
    target_critic: Mlp,
    actor_opt: AdamW,
    critic_opt: AdamW,
}

/// A batch: per-agent observations / next observations `[B, OBS]`, actions `[B, ACT]`, rewards
/// `[B, 1]`.
struct Batch {
    obs: Vec<Tensor>,
    next_obs: Vec<Tensor>,
    act: Vec<Tensor>,
    rew: Vec<Tensor>,
}

fn random_batch(b: usize, rng: &mut ChaCha8Rng) -> Result<Batch> {
    let mut u = |len: usize, lo: f32, hi: f32| -> Vec<f32> { (0..len).map(|_| rng.random_range(lo..hi)).collect() };
    let dev = &Device::Cpu;
    let mut batch = Batch { obs: vec![], next_obs: vec![], act: vec![], rew: vec![] };
    for _ in 0..N {
        batch.obs.push(Tensor::from_vec(u(b * OBS, -1.0, 1.0), (b, OBS), dev)?);
        batch.next_obs.push(Tensor::from_vec(u(b * OBS, -1.0, 1.0), (b, OBS), dev)?);
        batch.act.push(Tensor::from_vec(u(b * ACT, -1.0, 1.0), (b, ACT), dev)?);
        batch.rew.push(Tensor::from_vec(u(b, -1.0, 0.0), (b, 1), dev)?);
    }
    Ok(batch)
}

fn agents(rng: &mut ChaCha8Rng) -> Result<Vec<Agent>> {
    let params = ParamsAdamW { lr: LR, weight_decay: 0.0, ..Default::default() };
    (0..N)
        .map(|_| {
            let actor = Mlp::new([OBS, HIDDEN, HIDDEN, ACT], rng)?;
            let critic = Mlp::new([N * (OBS + ACT), HIDDEN, HIDDEN, 1], rng)?;
            Ok(Agent {
                target_actor: actor.copy()?,
                target_critic: critic.copy()?,
                actor_opt: AdamW::new(actor.vars.clone(), params.clone())?,
                critic_opt: AdamW::new(critic.vars.clone(), params.clone())?,
                actor,
                critic,
            })
        })
        .collect()
}

/// One update of all agents: critics, then actors, then both targets.
fn update(agents: &mut [Agent], b: &Batch) -> Result<f32> {
    let joint = |obs: &[Tensor], act: &[Tensor]| -> Result<Tensor> {
        let mut parts: Vec<Tensor> = obs.to_vec();
        parts.extend(act.iter().cloned());
        Tensor::cat(&parts, D::Minus1)
    };
    let next_act: Vec<Tensor> =
        agents.iter().zip(&b.next_obs).map(|(a, o)| a.target_actor.forward(o)?.tanh()).collect::<Result<_>>()?;
    let next_x = joint(&b.next_obs, &next_act)?.detach();
    let x = joint(&b.obs, &b.act)?;
    let mut total = 0f32;
    for (i, a) in agents.iter_mut().enumerate() {
        let y = (&b.rew[i] + (a.target_critic.forward(&next_x)? * GAMMA)?)?.detach();
        let loss = (a.critic.forward(&x)? - y)?.sqr()?.mean_all()?;
        total += loss.to_dtype(DType::F32)?.to_scalar::<f32>()?;
        a.critic_opt.step(&loss.backward()?)?;
    }
    for i in 0..N {
        let pre = agents[i].actor.forward(&b.obs[i])?;
        let mut act = b.act.clone();
        act[i] = pre.tanh()?;
        let q = agents[i].critic.forward(&joint(&b.obs, &act)?)?;
        let loss = ((q.mean_all()? * -1.0)? + (pre.sqr()?.mean_all()? * ACTION_REG)?)?;
        // Only the actor's variables step; the critic's gradients of this loss are dropped.
        agents[i].actor_opt.step(&loss.backward()?)?;
    }
    for a in agents.iter() {
        a.target_actor.soft_update_from(&a.actor)?;
        a.target_critic.soft_update_from(&a.critic)?;
    }
    Ok(total)
}

fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("candle_nn_update");
    group.sample_size(20);
    for b in [64usize, 256, 1024] {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut agents = agents(&mut rng).expect("agents");
        let batches: Vec<Batch> = (0..4).map(|_| random_batch(b, &mut rng).expect("batch")).collect();
        let mut k = 0;
        group.throughput(Throughput::Elements(b as u64));
        group.bench_with_input(BenchmarkId::new(format!("n{N}_obs{OBS}"), b), &b, |bench, _| {
            bench.iter(|| {
                k = (k + 1) % 4;
                black_box(update(&mut agents, black_box(&batches[k])).expect("update"))
            })
        });
    }
    group.finish();
}

fn main() {
    one_thread::main_on_one_thread(bench_update);
}
