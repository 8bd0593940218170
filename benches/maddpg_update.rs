//! One full MADDPG update of all agents (critics, actors, targets), one thread.
//!
//! Run: `cargo bench -p chrono-maddpg --bench maddpg_update`. Compare with
//! `python ../shared/peers/torch_maddpg.py B 100 1` (N=3, obs 18: PyTorch 10.7 ms at B=256,
//! 16.7 ms at B=1024 on the 2-core VM). Results are recorded in docs/maddpg-notes.md.

use std::hint::black_box;

#[path = "one_thread.rs"]
mod one_thread;

use chrono_maddpg::{Batch, MaddpgConfig};
use criterion::{BenchmarkId, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A batch of `b` random joint transitions (obs ~ U(-1, 1), actions ~ U(-1, 1), rewards ~ U(-1, 0)).
fn random_batch(n: usize, d: usize, b: usize, rng: &mut ChaCha8Rng) -> Batch {
    let mut u = |len: usize, lo: f32, hi: f32| -> Vec<f32> { (0..len).map(|_| rng.random_range(lo..hi)).collect() };
    let obs = u(b * n * d, -1.0, 1.0);
    let act = u(b * n * 2, -1.0, 1.0);
    let rew = u(b * n, -1.0, 0.0);
    let nobs = u(b * n * d, -1.0, 1.0);
    Batch::from_rows(n, d, &obs, &act, &rew, &nobs).expect("consistent batch")
}

fn bench_update(c: &mut Criterion) {
    let n = 3;
    let mut group = c.benchmark_group("maddpg_update");
    group.sample_size(20);
    for d in [18usize, 17] {
        for b in [32usize, 64, 256, 1024] {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let cfg = MaddpgConfig { batch_size: b, ..Default::default() };
            let mut learner = cfg.init(n, d, &mut rng).expect("valid config");
            // Four batches in rotation, as torch_maddpg.py does.
            let batches: Vec<Batch> = (0..4).map(|_| random_batch(n, d, b, &mut rng)).collect();
            let mut k = 0;
            group.throughput(Throughput::Elements(b as u64));
            group.bench_with_input(BenchmarkId::new(format!("n3_obs{d}"), b), &b, |bench, _| {
                bench.iter(|| {
                    k = (k + 1) % 4;
                    black_box(learner.update(black_box(&batches[k]), &mut rng).expect("update"))
                })
            });
        }
    }
    group.finish();
}

fn main() {
    one_thread::main_on_one_thread(bench_update);
}
