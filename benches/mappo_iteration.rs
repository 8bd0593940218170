//! One MAPPO iteration end to end, one thread: a rollout of 25 batched steps on the batched
//! world (acting included), GAE, and 4 epochs x 4 minibatches of clipped updates of the actor
//! and the value: chrono-mappo's training throughput in env steps per second.
//!
//! Run: `cargo bench -p chrono-mappo --bench mappo_iteration`. The PyTorch + VMAS peer at the
//! same settings: `peers/mappo_torch.py` (docs/experiments/how-fast-does-mappo-train.md).

use std::hint::black_box;

use chrono_env::{BatchEnv, BatchRollout, EnvConfig, Task};
use chrono_mappo::MappoConfig;
use criterion::{BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn bench_iteration(c: &mut Criterion) {
    let mut group = c.benchmark_group("mappo_iteration");
    group.sample_size(10);
    for envs in [256usize, 1024] {
        let cfg = MappoConfig { envs, ..Default::default() };
        let env_cfg = EnvConfig::default();
        let task = Task::from_index(3, 4).expect("task 4");
        let mut learner = cfg.init(3, chrono_env::obs_dim(3), &mut ChaCha8Rng::seed_from_u64(0)).expect("valid config");
        let mut env = BatchEnv::new(&env_cfg, task, envs, 1).expect("valid env");
        env.keep_final_obs(true);
        let mut ro = BatchRollout::new(&env);
        ro.reset(&mut env);
        let (mut prng, mut mrng) = (ChaCha8Rng::seed_from_u64(2), ChaCha8Rng::seed_from_u64(3));
        group.throughput(Throughput::Elements(cfg.env_steps_per_iteration()));
        group.bench_with_input(BenchmarkId::new("n3_task4", envs), &envs, |b, _| {
            b.iter(|| black_box(learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).expect("iteration")))
        });
    }
    group.finish();
}

fn main() {
    // One thread (must be set before candle's first matmul), as the peer runs torch.
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            std::env::set_var(var, "1");
        }
    }
    let mut c = Criterion::default().configure_from_args();
    bench_iteration(&mut c);
    c.final_summary();
}
