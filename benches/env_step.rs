//! Env step throughput: one step of the whole N-agent world, observations and rewards included,
//! resets every 25 steps. `cargo bench -p chrono-env`. Throughput is counted in env steps.
use chrono_env::{BatchEnv, EnvConfig, OrderContext, Policy, RandomPolicy, ScenarioParams, Task};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// Pre-drawn random actions, so the bench times the env and not the action sampler.
fn actions(len: usize, seed: u64) -> Vec<f32> {
    let mut a = vec![0f32; len];
    RandomPolicy.act(&[], &mut a, &mut ChaCha8Rng::seed_from_u64(seed));
    a
}

fn single(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_single");
    // The paper's observation, and N = 3 with the order inferred from rewards
    // (`env.context = "inferred"`), to price the inference.
    for (n, context, name) in [
        (3usize, OrderContext::None, "agents"),
        (8, OrderContext::None, "agents"),
        (3, OrderContext::Inferred, "agents-inferred"),
    ] {
        let sp = ScenarioParams {
            n_agents: n,
            beta: if context == OrderContext::None { 1.0 } else { 3.0 },
            context,
            ..Default::default()
        };
        let cfg = EnvConfig { scenario: sp, ..Default::default() };
        let mut env = cfg.init(Task::from_index(n, 0).unwrap()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let table = actions(2 * n * 64, 2);
        env.reset(&mut rng);
        let steps = 25 * 64u64;
        g.throughput(Throughput::Elements(steps));
        g.bench_function(BenchmarkId::new(name, n), |b| {
            b.iter(|| {
                let mut k = 0;
                for _ in 0..steps {
                    let a = &table[k * 2 * n..(k + 1) * 2 * n];
                    k = (k + 1) % 64;
                    if env.step(black_box(a)) {
                        env.reset(&mut rng);
                    }
                }
                black_box(env.obs()[0] as f64 + env.rewards()[0])
            })
        });
    }
    g.finish();
}

fn batched(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_batch");
    for (n, n_envs) in [(3usize, 1024usize), (3, 4096), (8, 1024)] {
        let cfg = EnvConfig { scenario: ScenarioParams { n_agents: n, ..Default::default() }, ..Default::default() };
        let mut batch = BatchEnv::new(&cfg, Task::from_index(n, 0).unwrap(), n_envs, 1).unwrap();
        batch.reset_all();
        let tables: Vec<Vec<f32>> = (0..4).map(|s| actions(2 * n * n_envs, s)).collect();
        g.throughput(Throughput::Elements(n_envs as u64 * 25));
        g.bench_function(BenchmarkId::new(format!("agents{n}"), n_envs), |b| {
            b.iter(|| {
                for t in 0..25 {
                    batch.step(black_box(&tables[t % 4]));
                }
                black_box(batch.obs()[0] as f64 + batch.rewards()[0])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, single, batched);
criterion_main!(benches);
