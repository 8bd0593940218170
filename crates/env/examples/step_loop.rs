//! A fixed number of env steps of one of benches/env_step.rs's cases, for a profiler or an
//! instruction counter, whose counts a busy machine does not change (the bench's wall times it
//! does): `cargo run --release -p chrono-env --example step_loop -- CASE STEPS`, CASE one of
//! `single3`, `single8`, `inferred3` (one world) or `batch3-1024`, `batch3-4096`, `batch8-1024`
//! (STEPS counts env steps: world steps summed over the batch). Instructions per env step are the
//! difference of two run lengths under `valgrind --tool=cachegrind --cache-sim=no`, divided by the
//! difference of their STEPS, so that construction and the first reset cancel.
use chrono_env::{BatchEnv, EnvConfig, OrderContext, Policy, RandomPolicy, ScenarioParams, Task};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// Pre-drawn random actions, as the bench draws them.
fn actions(len: usize, seed: u64) -> Vec<f32> {
    let mut a = vec![0f32; len];
    RandomPolicy.act(&[], &mut a, &mut ChaCha8Rng::seed_from_u64(seed));
    a
}

/// `steps` steps of one world of `n` agents with `context`, reset every episode.
fn single(n: usize, context: OrderContext, steps: u64) -> f64 {
    let beta = if context == OrderContext::None { 1.0 } else { 3.0 };
    let cfg = EnvConfig {
        scenario: ScenarioParams { n_agents: n, beta, context, ..Default::default() },
        ..Default::default()
    };
    let mut env = cfg.init(Task::from_index(n, 0).expect("task")).expect("env");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let table = actions(2 * n * 64, 2);
    env.reset(&mut rng);
    let mut sum = 0.0;
    for (_, a) in (0..steps).zip(table.chunks_exact(2 * n).cycle()) {
        if env.step(black_box(a)) {
            env.reset(&mut rng);
        }
        sum += env.obs()[0] as f64 + env.rewards()[0];
    }
    sum
}

/// `steps / n_envs` steps of a batch of `n_envs` worlds of `n` agents.
fn batched(n: usize, n_envs: usize, steps: u64) -> f64 {
    let cfg = EnvConfig { scenario: ScenarioParams { n_agents: n, ..Default::default() }, ..Default::default() };
    let mut batch = BatchEnv::new(&cfg, Task::from_index(n, 0).expect("task"), n_envs, 1).expect("batch");
    batch.reset_all();
    let tables: Vec<Vec<f32>> = (0..4).map(|s| actions(2 * n * n_envs, s)).collect();
    let mut sum = 0.0;
    for (_, a) in (0..steps / n_envs as u64).zip(tables.iter().cycle()) {
        batch.step(black_box(a));
        sum += batch.obs()[0] as f64 + batch.rewards()[0];
    }
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: step_loop CASE STEPS (CASE: single3 single8 inferred3 batch3-1024 batch3-4096 batch8-1024)";
    let (case, steps) = match (args.get(1), args.get(2).and_then(|s| s.parse::<u64>().ok())) {
        (Some(case), Some(steps)) => (case.as_str(), steps),
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let start = std::time::Instant::now();
    let sum = match case {
        "single3" => single(3, OrderContext::None, steps),
        "single8" => single(8, OrderContext::None, steps),
        "inferred3" => single(3, OrderContext::Inferred, steps),
        "batch3-1024" => batched(3, 1024, steps),
        "batch3-4096" => batched(3, 4096, steps),
        "batch8-1024" => batched(8, 1024, steps),
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let seconds = start.elapsed().as_secs_f64();
    println!("{case}: {steps} env steps in {seconds:.3} s ({:.2} M/s); checksum {sum:e}", steps as f64 / seconds / 1e6);
}
