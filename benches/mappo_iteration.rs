//! One MAPPO iteration end to end, one thread: a rollout of 25 batched steps on the batched
//! world (acting included), GAE, and 4 epochs x 4 minibatches of clipped updates of the actor
//! and the value: chrono-mappo's training throughput in env steps per second
//! (`mappo_iteration/n3_task4/<worlds>`), the same iteration in floating-point operations of its
//! matrix products per second (`mappo_iteration_flops/n3_task4/256`, criterion's elem/s being
//! FLOP/s; `MappoConfig::matmul_flops_per_iteration` counts them), and beside it one core's
//! single-precision FMA peak, measured (`fma_peak/...`: independent FMA chains as wide as the CPU
//! offers, so the ratio of the two is the iteration's share of the peak).
//!
//! Run: `cargo bench -p chrono-mappo --bench mappo_iteration`. The PyTorch + VMAS peer at the
//! same settings: `peers/mappo_torch.py` (docs/experiments/how-fast-does-mappo-train.md).

use std::hint::black_box;

use chrono_env::{BatchEnv, BatchRollout, EnvConfig, Task};
use chrono_mappo::{Mappo, MappoConfig};
use criterion::{BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The preset's learner (`MappoConfig` defaults but `envs`) on task 4 of N = 3, its worlds reset.
fn setup(envs: usize) -> (MappoConfig, Mappo, BatchEnv, BatchRollout) {
    let cfg = MappoConfig { envs, ..Default::default() };
    let task = Task::from_index(3, 4).expect("task 4");
    let learner = cfg.init(3, chrono_env::obs_dim(3), &mut ChaCha8Rng::seed_from_u64(0)).expect("valid config");
    let mut env = BatchEnv::new(&EnvConfig::default(), task, envs, 1).expect("valid env");
    env.keep_final_obs(true);
    let mut ro = BatchRollout::new(&env);
    ro.reset(&mut env);
    (cfg, learner, env, ro)
}

fn bench_iteration(c: &mut Criterion) {
    let mut group = c.benchmark_group("mappo_iteration");
    group.sample_size(10);
    for envs in [256usize, 1024] {
        let (cfg, mut learner, mut env, mut ro) = setup(envs);
        let (mut prng, mut mrng) = (ChaCha8Rng::seed_from_u64(2), ChaCha8Rng::seed_from_u64(3));
        group.throughput(Throughput::Elements(cfg.env_steps_per_iteration()));
        group.bench_with_input(BenchmarkId::new("n3_task4", envs), &envs, |b, _| {
            b.iter(|| black_box(learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).expect("iteration")))
        });
    }
    group.finish();

    // The same iteration counted in FLOPs of its matrix products.
    let mut group = c.benchmark_group("mappo_iteration_flops");
    group.sample_size(10);
    let (cfg, mut learner, mut env, mut ro) = setup(256);
    let (mut prng, mut mrng) = (ChaCha8Rng::seed_from_u64(2), ChaCha8Rng::seed_from_u64(3));
    group.throughput(Throughput::Elements(cfg.matmul_flops_per_iteration(3, chrono_env::obs_dim(3))));
    group.bench_with_input(BenchmarkId::new("n3_task4", 256), &256, |b, _| {
        b.iter(|| black_box(learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).expect("iteration")))
    });
    group.finish();
}

/// Multiply-add chains per call of [`fma_chains`]: independent, so that every FMA unit is fed
/// (latency 4-5 cycles, 2 units on the x86 cores chrono targets: at least 10 chains in flight).
const CHAINS: usize = 12;
/// FMAs per chain per call.
const ROUNDS: usize = 4096;

/// One core's FMA peak in single precision: `CHAINS` independent chains of `ROUNDS` FMAs on
/// the widest vectors the CPU has (AVX-512, else AVX2 + FMA), 2 FLOPs per lane each.
fn bench_fma_peak(c: &mut Criterion) {
    let mut group = c.benchmark_group("fma_peak");
    group.sample_size(10);
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            group.throughput(Throughput::Elements((CHAINS * ROUNDS * 16 * 2) as u64));
            // SAFETY: the CPU has AVX-512F (checked above).
            group.bench_function("avx512_f32", |b| b.iter(|| unsafe { fma_chains_avx512(black_box(0.5)) }));
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            group.throughput(Throughput::Elements((CHAINS * ROUNDS * 8 * 2) as u64));
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            group.bench_function("avx2_fma_f32", |b| b.iter(|| unsafe { fma_chains_avx2(black_box(0.5)) }));
        }
    }
    group.finish();
}

/// `CHAINS` chains `x <- x * a + b` of `ROUNDS` steps on 8-lane vectors; their sum, so that
/// nothing is optimized away.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_chains_avx2(seed: f32) -> f32 {
    use std::arch::x86_64::*;
    let (a, b) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
    let mut acc = [_mm256_set1_ps(seed); CHAINS];
    for _ in 0..ROUNDS {
        for x in acc.iter_mut() {
            *x = _mm256_fmadd_ps(*x, a, b);
        }
    }
    let mut lanes = [0f32; 8];
    let sum = acc.iter().fold(_mm256_setzero_ps(), |s, x| _mm256_add_ps(s, *x));
    _mm256_storeu_ps(lanes.as_mut_ptr(), sum);
    lanes.iter().sum()
}

/// As [`fma_chains_avx2`] on 16-lane vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma_chains_avx512(seed: f32) -> f32 {
    use std::arch::x86_64::*;
    let (a, b) = (_mm512_set1_ps(0.999_999), _mm512_set1_ps(1e-7));
    let mut acc = [_mm512_set1_ps(seed); CHAINS];
    for _ in 0..ROUNDS {
        for x in acc.iter_mut() {
            *x = _mm512_fmadd_ps(*x, a, b);
        }
    }
    _mm512_reduce_add_ps(acc.iter().fold(_mm512_setzero_ps(), |s, x| _mm512_add_ps(s, *x)))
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
    bench_fma_peak(&mut c);
    c.final_summary();
}
