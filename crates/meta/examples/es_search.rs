//! Dev probe: evolution-strategies fine-tuning of a checkpoint's actors on the team return
//! (antithetic pairs on common episodes), within an episode budget.
//! probe_es CKPT TASK BETA EPISODES PAIRS SIGMA LR SEED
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

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 9 {
        eprintln!(
            "usage: probe_es CKPT TASK BETA EPISODES PAIRS SIGMA LR SEED (a dev probe: 3 agents, default MADDPG sizes)"
        );
        std::process::exit(2);
    }
    let path = &a[1];
    let task: usize = a[2].parse().unwrap();
    let beta: f64 = a[3].parse().unwrap();
    let episodes: usize = a[4].parse().unwrap();
    let pairs: usize = a[5].parse().unwrap();
    let sigma: f32 = a[6].parse().unwrap();
    let lr: f32 = a[7].parse().unwrap();
    let seed: u64 = a[8].parse().unwrap();
    let mut ec = EnvConfig::default();
    ec.scenario.beta = beta;
    let t = Task::from_index(ec.scenario.n_agents, task).unwrap();
    let mut env = ec.init(t).unwrap();
    let mut m = Maddpg::load(&MaddpgConfig::default(), path, ec.scenario.n_agents, env.obs_dim()).unwrap();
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
