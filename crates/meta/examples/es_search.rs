//! Evolution-strategies search on a checkpoint's actors: is there a direction near the pre-trained
//! weights that raises the team return itself, without a critic? Antithetic pairs of Gaussian
//! perturbations (scale SIGMA) of the actor parameters play common episodes; their return
//! differences estimate the gradient, and Adam (rate LR) ascends it, within a budget of EPISODES
//! training episodes. Prints the evaluation return (the 100 fixed evaluation episodes of
//! `[eval]`) at the start and at every quarter of the budget. N = 3 agents, the paper's
//! observation, the default MADDPG sizes; the critics are untouched.
//!
//!   cargo run --release -p chrono-meta --example es_search -- CKPT TASK BETA EPISODES PAIRS SIGMA LR SEED
//!
//! Used in docs/experiments/what-limits-meta-at-beta-1.md, "No improvement near theta".
use chrono_env::{EnvConfig, Rollout, Task};
use chrono_maddpg::{Maddpg, MaddpgConfig};
use chrono_meta::{evaluate, EvalConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

const USAGE: &str = "usage: es_search CKPT TASK BETA EPISODES PAIRS SIGMA LR SEED \
(3 agents, the paper's observation, default MADDPG sizes)";

/// Argument `i`, named `name` in the usage line; a value that does not parse is a usage error.
fn arg<T: std::str::FromStr>(a: &[String], i: usize, name: &str) -> T {
    a[i].parse().unwrap_or_else(|_| fail(2, &format!("{name} {:?}: not a valid value\n{USAGE}", a[i])))
}

fn fail(code: i32, msg: &str) -> ! {
    eprintln!("es_search: {msg}");
    std::process::exit(code)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 9 {
        fail(2, USAGE);
    }
    let path = &a[1];
    let task: usize = arg(&a, 2, "TASK");
    let beta: f64 = arg(&a, 3, "BETA");
    let episodes: usize = arg(&a, 4, "EPISODES");
    let pairs: usize = arg(&a, 5, "PAIRS");
    let sigma: f32 = arg(&a, 6, "SIGMA");
    let lr: f32 = arg(&a, 7, "LR");
    let seed: u64 = arg(&a, 8, "SEED");
    if pairs == 0 || episodes < 2 * pairs {
        fail(2, &format!("EPISODES {episodes} must be at least 2 x PAIRS {pairs} (one antithetic pair = 2 episodes)"));
    }
    let mut ec = EnvConfig::default();
    ec.scenario.beta = beta;
    let t = Task::from_index(ec.scenario.n_agents, task).unwrap_or_else(|e| fail(2, &format!("TASK {task}: {e}")));
    let mut env = ec.init(t).unwrap_or_else(|e| fail(2, &format!("BETA {beta}: {e}")));
    let mut m = Maddpg::load(&MaddpgConfig::default(), path, ec.scenario.n_agents, env.obs_dim())
        .unwrap_or_else(|e| fail(1, &format!("CKPT {path}: {e}")));
    let n_actor = m.layout().actor_len;
    let mut full = m.params().to_vec();
    let cfg = EvalConfig::default();
    let eval = |m: &Maddpg, env: &mut chrono_env::Env| {
        let mut p = m.actor_snapshot();
        evaluate(env, &[t], &mut p, &cfg).unwrap().mean
    };
    print!("start {:.2}", eval(&m, &mut env));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ro = Rollout::new(&env);
    let (mut mom, mut vel) = (vec![0f32; n_actor], vec![0f32; n_actor]);
    let iters = episodes / (2 * pairs);
    let mut eps = vec![0f32; n_actor];
    for it in 0..iters {
        let mut g = vec![0f32; n_actor];
        let base = full.clone();
        for _ in 0..pairs {
            for e in eps.iter_mut() {
                *e = normal(&mut rng);
            }
            let ep_seed: u64 = rng.random();
            let mut r = [0f64; 2];
            for (k, sgn) in [1f32, -1.0].iter().enumerate() {
                let mut p = base.clone();
                for j in 0..n_actor {
                    p[j] += sgn * sigma * eps[j];
                }
                m.set_params(&p).unwrap();
                let mut pol = m.actor_snapshot();
                let mut er = ChaCha8Rng::seed_from_u64(ep_seed);
                let mut nr = ChaCha8Rng::seed_from_u64(0);
                r[k] = ro.episode(&mut env, &mut pol, &mut (), &mut er, &mut nr).team_return;
            }
            let w = ((r[0] - r[1]) / (2.0 * pairs as f64 * sigma as f64)) as f32;
            for j in 0..n_actor {
                g[j] += w * eps[j];
            }
        }
        // Adam ascent on g.
        let tt = (it + 1) as i32;
        for j in 0..n_actor {
            mom[j] = 0.9 * mom[j] + 0.1 * g[j];
            vel[j] = 0.999 * vel[j] + 0.001 * g[j] * g[j];
            let mh = mom[j] / (1.0 - 0.9f32.powi(tt));
            let vh = vel[j] / (1.0 - 0.999f32.powi(tt));
            full[j] = base[j] + lr * mh / (vh.sqrt() + 1e-8);
        }
        m.set_params(&full).unwrap();
        if (it + 1) % (iters / 4).max(1) == 0 {
            print!("  {}ep {:.2}", (it + 1) * 2 * pairs, eval(&m, &mut env));
        }
    }
    println!();
}
