//! Dev probe: team return of a checkpoint's online actors vs its target actors (the Polyak
//! average of recent online actors) on the evaluation episodes of one task.
//! cargo run --release -p chrono-meta --example probe_average -- CKPT TASK BETA
use chrono_env::{EnvConfig, Task};
use chrono_maddpg::{Maddpg, MaddpgConfig};
use chrono_meta::{evaluate, EvalConfig};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 4 {
        eprintln!("usage: probe_average CKPT TASK BETA (a dev probe: 3 agents, default MADDPG sizes)");
        std::process::exit(2);
    }
    let (path, task, beta) = (&a[1], a[2].parse::<usize>().unwrap(), a[3].parse::<f64>().unwrap());
    let mut ec = EnvConfig::default();
    ec.scenario.beta = beta;
    let t = Task::from_index(ec.scenario.n_agents, task).unwrap();
    let mut env = ec.init(t).unwrap();
    let m = Maddpg::load(&MaddpgConfig::default(), path, ec.scenario.n_agents, env.obs_dim()).unwrap();
    let mut online = m.actor_snapshot();
    let mut tm = m.clone();
    let n_actor = m.layout().actor_len;
    let mut p = m.params().to_vec();
    p[..n_actor].copy_from_slice(&m.target_params()[..n_actor]);
    tm.set_params(&p).unwrap();
    let mut target = tm.actor_snapshot();
    let cfg = EvalConfig::default();
    let so = evaluate(&mut env, &[t], &mut online, &cfg).unwrap();
    let st = evaluate(&mut env, &[t], &mut target, &cfg).unwrap();
    println!("online {:.2}  target {:.2}", so.mean, st.mean);
}
