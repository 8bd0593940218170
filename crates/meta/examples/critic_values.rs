//! Does a checkpoint's critic know that an agent resting short of its landmark should move onto
//! it? Plays the deterministic policy on the evaluation episodes to the last step, then for every
//! agent compares `Q_i(s, mu(s) + delta u_i)` with `Q_i(s, mu(s))`, `u_i` the unit vector to its
//! landmark, and prints the mean difference per delta (and the resting distance), beside the same
//! difference measured by playing the perturbed action out (40 steps, gamma 0.95). N = 3 agents,
//! the paper's observation, the default MADDPG sizes.
//!
//!   cargo run --release -p chrono-meta --example critic_values -- CKPT TASK BETA
//!
//! Used in docs/experiments/what-limits-meta-at-beta-1.md, "What the gap is made of".
use chrono_env::{EnvConfig, Rollout, Task};
use chrono_maddpg::{Batch, Maddpg, MaddpgConfig};
use chrono_meta::EvalConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const USAGE: &str = "usage: critic_values CKPT TASK BETA (3 agents, the paper's observation, default MADDPG sizes)";

/// Argument `i`, named `name` in the usage line; a value that does not parse is a usage error.
fn arg<T: std::str::FromStr>(a: &[String], i: usize, name: &str) -> T {
    a[i].parse().unwrap_or_else(|_| fail(2, &format!("{name} {:?}: not a valid value\n{USAGE}", a[i])))
}

fn fail(code: i32, msg: &str) -> ! {
    eprintln!("critic_values: {msg}");
    std::process::exit(code)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 4 {
        fail(2, USAGE);
    }
    let mut ec = EnvConfig::default();
    ec.scenario.beta = arg(&a, 3, "BETA");
    let n = ec.scenario.n_agents;
    let t: usize = arg(&a, 2, "TASK");
    let task = Task::from_index(n, t).unwrap_or_else(|e| fail(2, &format!("TASK {t}: {e}")));
    let mut env = ec.init(task).unwrap_or_else(|e| fail(2, &format!("BETA {}: {e}", a[3])));
    let d = env.obs_dim();
    let m =
        Maddpg::load(&MaddpgConfig::default(), &a[1], n, d).unwrap_or_else(|e| fail(1, &format!("CKPT {}: {e}", a[1])));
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
