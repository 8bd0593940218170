//! Dev probe: does a checkpoint's critic know that an agent resting short of its landmark should
//! move onto it? Plays the deterministic policy on the evaluation episodes to the last step, then
//! for every agent compares `Q_i(s, mu(s) + delta u_i)` with `Q_i(s, mu(s))`, `u_i` the unit
//! vector to its landmark, and prints the mean difference per delta (and the resting distance).
//! probe_critic CKPT TASK BETA
use chrono_env::{EnvConfig, Rollout, Task};
use chrono_maddpg::{Batch, Maddpg, MaddpgConfig};
use chrono_meta::EvalConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 4 {
        eprintln!("usage: probe_critic CKPT TASK BETA (a dev probe: 3 agents, the paper's observation)");
        std::process::exit(2);
    }
    let mut ec = EnvConfig::default();
    ec.scenario.beta = a[3].parse().unwrap();
    let n = ec.scenario.n_agents;
    let task = Task::from_index(n, a[2].parse().unwrap()).unwrap();
    let mut env = ec.init(task).unwrap();
    let d = env.obs_dim();
    let m = Maddpg::load(&MaddpgConfig::default(), &a[1], n, d).unwrap();
    let mut pol = m.actor_snapshot();
    let cfg = EvalConfig::default();
    let mut ro = Rollout::new(&env);
    let deltas = [-0.2f32, -0.1, -0.05, 0.0, 0.05, 0.1, 0.2];
    let mut sum = vec![0f64; deltas.len()];
    // The same difference measured: from the resting state, agent i's discounted reward over
    // 40 steps (gamma 0.95, the critic's horizon) when its first action is perturbed, policy after.
    let mut mc = vec![0f64; deltas.len()];
    let gamma = 0.95f64;
    let (mut count, mut rest) = (0usize, 0f64);
    for k in 0..cfg.episodes {
        let mut er = cfg.episode_rng(k);
        ro.episode(&mut env, &mut pol, &mut (), &mut er, &mut ChaCha8Rng::seed_from_u64(0));
        let obs = env.obs().to_vec();
        let mut mu = vec![0f32; 2 * n];
        m.act_deterministic(&obs, &mut mu).unwrap();
        for i in 0..n {
            let o = &obs[i * d..(i + 1) * d];
            let (lx, ly) = (o[4 + 2 * i], o[5 + 2 * i]);
            let r = (lx * lx + ly * ly).sqrt();
            if r < 1e-4 {
                continue;
            }
            rest += r as f64;
            count += 1;
            let rows = deltas.len();
            let mut act = Vec::with_capacity(rows * 2 * n);
            for &dl in &deltas {
                let mut a = mu.clone();
                a[2 * i] += dl * lx / r;
                a[2 * i + 1] += dl * ly / r;
                act.extend(a);
            }
            let ob: Vec<f32> = (0..rows).flat_map(|_| obs.iter().copied()).collect();
            let b = Batch::from_rows(n, d, &ob, &act, &vec![0.0; rows * n], &ob).unwrap();
            let q = m.q_values(&b).unwrap(); // [N, rows]
            let q0 = q[i * rows + 3];
            for (j, s) in sum.iter_mut().enumerate() {
                *s += (q[i * rows + j] - q0) as f64;
            }
            let start = *env.state();
            let mut ret = vec![0f64; rows];
            for (j, r) in ret.iter_mut().enumerate() {
                env.set_state(start);
                let mut act = act[j * 2 * n..(j + 1) * 2 * n].to_vec();
                let mut g = 1.0;
                for _ in 0..40 {
                    env.step(&act);
                    *r += g * env.rewards()[i];
                    g *= gamma;
                    let o = env.obs().to_vec();
                    m.act_deterministic(&o, &mut act).unwrap();
                }
            }
            for (j, s) in mc.iter_mut().enumerate() {
                *s += ret[j] - ret[3];
            }
        }
    }
    print!("resting distance {:.4} m over {count} agents; mean Q_i(mu + delta u) - Q_i(mu):", rest / count as f64);
    for (dl, s) in deltas.iter().zip(&sum) {
        print!("  {dl:+}: {:+.4}", s / count as f64);
    }
    println!();
    print!("measured (40 steps, gamma 0.95):");
    for (dl, s) in deltas.iter().zip(&mc) {
        print!("  {dl:+}: {:+.4}", s / count as f64);
    }
    println!();
}
