//! How the scripted controller's default gains were chosen: a grid search on training task 0,
//! reset seeds 10_000..10_200 (never the evaluation seeds), for beta = 1 and beta = 2.
//!
//!   cargo run --release -p chrono-env --example tune_scripted
//!
//! Prints the best gains per beta beside the defaults' score; the result and its use are in
//! docs/implementation-details.md (the scripted controller).
use chrono_env::scripted::ScriptedGains;
use chrono_env::{EnvConfig, Rollout, ScenarioParams, ScriptedPolicy, Task};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn score(beta: f64, g: ScriptedGains) -> f64 {
    let cfg = EnvConfig { scenario: ScenarioParams { beta, ..Default::default() }, ..Default::default() };
    let task = Task::from_index(3, 0).unwrap();
    let mut env = cfg.init(task).unwrap();
    let mut ro = Rollout::new(&env);
    let mut pol = ScriptedPolicy::with_gains(task, beta, g);
    let mut total = 0.0;
    for seed in 10_000..10_200u64 {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        total += ro.episode(&mut env, &mut pol, &mut (), &mut r.clone(), &mut r).team_return;
    }
    total / 200.0
}

fn main() {
    for beta in [1.0, 2.0] {
        let mut best = (f64::NEG_INFINITY, ScriptedGains::default());
        for kp in [3.0, 5.0, 8.0, 12.0, 20.0] {
            for kd in [0.5, 1.0, 1.5, 2.0, 3.0] {
                for repulsion in [0.0, 2.0, 4.0, 8.0] {
                    for safe_distance in [0.3, 0.33, 0.36, 0.42] {
                        let g = ScriptedGains { kp, kd, repulsion, safe_distance };
                        let s = score(beta, g);
                        if s > best.0 {
                            best = (s, g);
                        }
                    }
                }
            }
        }
        println!(
            "beta {beta}: best {:.3} with {:?}; default gains {:.3}",
            best.0,
            best.1,
            score(beta, ScriptedGains::default())
        );
    }
}
