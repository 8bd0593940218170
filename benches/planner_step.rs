//! One planning step of the order-aware planner at its default budget, from the first step of an
//! episode (the whole episode in view: the most expensive step), N = 3 and N = 4 at beta 3.
//! `cargo bench -p chrono-env --bench planner_step`. Throughput is counted in the env steps of the
//! candidate rollouts (samples x horizon x iterations), so it reads directly against
//! `env_batch` of `benches/env_step.rs` and against `dynamics`, the batched world stepped at the
//! planner's own width without observations.
use chrono_env::{BatchEnv, EnvConfig, Planner, PlannerConfig, Policy, RandomPolicy, ScenarioParams, Task};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn world(n: usize) -> EnvConfig {
    EnvConfig { scenario: ScenarioParams { n_agents: n, beta: 3.0, ..Default::default() }, ..Default::default() }
}

fn planning_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("planner");
    let pc = PlannerConfig::default();
    for n in [3usize, 4] {
        let cfg = world(n);
        let task = Task::from_index(n, 1).unwrap();
        let mut env = cfg.init(task).unwrap();
        env.reset(&mut ChaCha8Rng::seed_from_u64(1));
        let mut planner: Planner = pc.init(&cfg, task).unwrap();
        let steps = (pc.samples * pc.horizon.min(cfg.scenario.episode_len) * pc.iterations) as u64;
        g.throughput(Throughput::Elements(steps));
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut actions = vec![0f32; 2 * n];
        let obs = env.obs().to_vec();
        g.bench_function(BenchmarkId::new("first-step", n), |b| {
            b.iter(|| {
                planner.act_in(&env, &obs, &mut actions, &mut rng);
                black_box(actions[0])
            })
        });
        // The batched world alone at the planner's width: set from one state, 25 steps of dynamics.
        let mut batch = BatchEnv::new(&cfg, task, pc.samples, 0).unwrap();
        let mut table = vec![0f32; 2 * n * pc.samples];
        RandomPolicy.act(&[], &mut table, &mut ChaCha8Rng::seed_from_u64(3));
        g.throughput(Throughput::Elements((pc.samples * cfg.scenario.episode_len) as u64));
        g.bench_function(BenchmarkId::new("dynamics", n), |b| {
            b.iter(|| {
                batch.set_all(env.state());
                for _ in 0..cfg.scenario.episode_len {
                    batch.step_dynamics(black_box(&table));
                }
                black_box(batch.rewards()[0])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, planning_step);
criterion_main!(benches);
