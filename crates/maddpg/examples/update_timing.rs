//! Quick min/median timing of `Maddpg::update` (robust to a busy second core; criterion's
//! `benches/maddpg_update.rs` is the reference measurement).
//!
//! `RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1 cargo run --release -p chrono-maddpg \
//!  --example update_timing -- [obs_dim] [batch...]`
//!
//! `MATD3=1` times the MATD3 learner of configs/matd3.toml instead (twin critics, target noise
//! 0.2, policy delay 2); `WARMUP=K` sets the untimed updates before timing (default 10). Its
//! numbers are in docs/performance.md and docs/maddpg-notes.md.

use std::time::Instant;

use chrono_maddpg::{Batch, MaddpgConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse()).collect::<Result<_, _>>()?;
    let d = args.first().copied().unwrap_or(18);
    let batches: Vec<usize> = if args.len() > 1 { args[1..].to_vec() } else { vec![32, 64, 256, 1024] };
    let n = 3;
    let matd3 = std::env::var("MATD3").is_ok_and(|v| v == "1");
    let cfg = if matd3 {
        MaddpgConfig { twin_critics: true, target_noise: 0.2, policy_delay: 2, tau: 0.001, ..Default::default() }
    } else {
        MaddpgConfig::default()
    };
    for b in batches {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut learner = cfg.init(n, d, &mut rng)?;
        let mut u = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let data: Vec<Batch> = (0..4)
            .map(|_| Batch::from_rows(n, d, &u(b * n * d), &u(b * n * 2), &u(b * n), &u(b * n * d)))
            .collect::<Result<_, _>>()?;
        let reps = (20_000 / b).clamp(30, 400);
        let warm: usize = std::env::var("WARMUP").ok().and_then(|s| s.parse().ok()).unwrap_or(10);
        for k in 0..warm {
            learner.update(&data[k % 4], &mut ChaCha8Rng::seed_from_u64(0))?;
        }
        let mut times = Vec::with_capacity(reps);
        let mut noise = ChaCha8Rng::seed_from_u64(1);
        for k in 0..reps {
            let t = Instant::now();
            learner.update(&data[k % 4], &mut noise)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let what = if matd3 { "MATD3" } else { "MADDPG" };
        println!(
            "{what} n=3 obs={d} batch={b}: min {:.3} ms  median {:.3} ms  ({reps} updates)",
            times[0],
            times[reps / 2]
        );
    }
    Ok(())
}
