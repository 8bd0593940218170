//! Train MAPPO on one order and report how fast it gets within a margin of the scripted
//! controller on the evaluation episodes (the same 100 fixed episodes `chrono eval` uses).
//!
//! ```sh
//! cargo run --release -p chrono-mappo --example mappo_task -- --task 4 --seed 1 --iterations 400
//! ```
//!
//! Flags (all optional): `--task T` (default 4), `--beta B` (1), `--seed S` (1),
//! `--iterations N` (400; the learning rate anneals over them), `--envs E` (the config's 1024),
//! `--eval-every K` (5 iterations), `--margin M` (1: stop once within M of the scripted
//! controller), `--seconds S` (300: stop after S CPU seconds of training), `--reward own|team`,
//! `--lr X` (both learning rates), `--epochs K`, `--minibatches M`.
//! Prints one CSV row per evaluation: iteration, env steps, training wall seconds (evaluation
//! excluded), its CPU seconds, the evaluation's mean team return, and the scripted controller's on the same
//! episodes; then one summary line.

use std::time::Instant;

use chrono_env::{BatchEnv, BatchRollout, EnvConfig, PerWorld, ScenarioParams, ScriptedPolicy, Task};
use chrono_mappo::{evaluate_batched, MappoConfig, RewardMode};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `chrono_meta::EvalConfig`'s default evaluation seed: the episodes every chrono evaluation plays.
const EVAL_SEED: u64 = 20_230_916;
/// Evaluation episodes (chrono's default).
const EVAL_EPISODES: usize = 100;

/// CPU seconds this process has used (user + system, from `/proc/self/stat`; Linux), or NaN
/// where that file is not there: on a machine shared with other work, the time the training
/// would take on a core of its own.
fn cpu_seconds() -> f64 {
    /// Clock ticks per second of `/proc/self/stat` (`sysconf(_SC_CLK_TCK)`, 100 on Linux).
    const CLK_TCK: f64 = 100.0;
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    match (f.get(11).and_then(|v| v.parse::<f64>().ok()), f.get(12).and_then(|v| v.parse::<f64>().ok())) {
        (Some(u), Some(s)) => (u + s) / CLK_TCK,
        _ => f64::NAN,
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> Result<T, String> {
    match args.iter().position(|a| a == name) {
        None => Ok(default),
        Some(i) => {
            let v = args.get(i + 1).ok_or(format!("{name}: missing value"))?;
            v.parse().map_err(|_| format!("{name} = {v}: not a valid value"))
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task_ix: usize = arg(&args, "--task", 4)?;
    let beta: f64 = arg(&args, "--beta", 1.0)?;
    let seed: u64 = arg(&args, "--seed", 1)?;
    let iterations: u64 = arg(&args, "--iterations", 400)?;
    let eval_every: u64 = arg(&args, "--eval-every", 5)?;
    let margin: f64 = arg(&args, "--margin", 1.0)?;
    let seconds: f64 = arg(&args, "--seconds", 300.0)?;
    let reward: String = arg(&args, "--reward", "own".to_string())?;
    let mut cfg = MappoConfig::default();
    cfg.envs = arg(&args, "--envs", cfg.envs)?;
    cfg.actor_lr = arg(&args, "--lr", cfg.actor_lr)?;
    cfg.value_lr = cfg.actor_lr;
    cfg.epochs = arg(&args, "--epochs", cfg.epochs)?;
    cfg.minibatches = arg(&args, "--minibatches", cfg.minibatches)?;
    cfg.validate().map_err(|e| e.to_string())?;
    cfg.reward = match reward.as_str() {
        "own" => RewardMode::Own,
        "team" => RewardMode::Team,
        r => return Err(format!("--reward = {r}: must be own or team")),
    };
    let env_cfg = EnvConfig { scenario: ScenarioParams { beta, ..Default::default() }, ..Default::default() };
    let task = Task::from_index(3, task_ix).map_err(|e| format!("--task: {e}"))?;
    let e = |e: chrono_mappo::Error| e.to_string();
    let stream = |s: u64| {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(s);
        r
    };
    let (mut init_rng, mut policy_rng, mut mb_rng) = (stream(0), stream(2), stream(3));
    let n = env_cfg.scenario.n_agents;
    let mut learner = cfg.init(n, chrono_env::obs_dim(n), &mut init_rng).map_err(e)?;
    // Env resets: the batch's own per-world streams of a seed derived from the run seed.
    let mut env = BatchEnv::new(&env_cfg, task, cfg.envs, seed ^ 0x5eed_0001).map_err(|e| e.to_string())?;
    env.keep_final_obs(true);
    let mut ro = BatchRollout::new(&env);
    ro.reset(&mut env);
    let scripted = mean(
        &evaluate_batched(
            &env_cfg,
            task,
            EVAL_EPISODES,
            EVAL_SEED,
            &mut PerWorld::new(ScriptedPolicy::new(task, beta)),
        )
        .map_err(e)?,
    );
    println!("iteration,env_steps,wall_s,cpu_s,eval_return,scripted_return");
    let (mut wall, mut steps) = (0.0f64, 0u64);
    // CPU time of training alone: evaluations' CPU time is subtracted as it is spent.
    let (mut eval_cpu, cpu0) = (0.0f64, cpu_seconds());
    let mut reached: Option<(u64, u64, f64, f64)> = None;
    let mut last = f64::NAN;
    for it in 0..iterations {
        let t0 = Instant::now();
        learner.set_lr_scale(cfg.lr_scale(it, iterations));
        let s = learner.iterate(&mut env, &mut ro, &mut policy_rng, &mut mb_rng).map_err(e)?;
        wall += t0.elapsed().as_secs_f64();
        steps += s.env_steps;
        if (it + 1) % eval_every == 0 || it + 1 == iterations || cpu_seconds() - cpu0 - eval_cpu >= seconds {
            let c0 = cpu_seconds();
            let mut actor = learner.actor(true).map_err(e)?;
            last = mean(&evaluate_batched(&env_cfg, task, EVAL_EPISODES, EVAL_SEED, &mut actor).map_err(e)?);
            let cpu = c0 - cpu0 - eval_cpu;
            eval_cpu += cpu_seconds() - c0;
            println!("{},{steps},{wall:.2},{cpu:.2},{last:.3},{scripted:.3}", it + 1);
            if reached.is_none() && last >= scripted - margin {
                reached = Some((it + 1, steps, wall, cpu));
                break;
            }
        }
        if cpu_seconds() - cpu0 - eval_cpu >= seconds {
            break;
        }
    }
    match reached {
        Some((it, st, w, c)) => println!(
            "reached {last:.2} (scripted {scripted:.2}, margin {margin}) at iteration {it}, {st} env steps, {w:.1} s of training ({c:.1} CPU s): {:.0} env steps per CPU second",
            st as f64 / c
        ),
        None => {
            let c = cpu_seconds() - cpu0 - eval_cpu;
            println!(
                "not within {margin} of scripted {scripted:.2}: last {last:.2} after {steps} env steps, {wall:.1} s of training ({c:.1} CPU s): {:.0} env steps per CPU second",
                steps as f64 / c
            )
        }
    }
    Ok(())
}

fn main() {
    // One thread, one core (must be set before candle's first matmul); a caller may override.
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            std::env::set_var(var, "1");
        }
    }
    if let Err(msg) = run() {
        eprintln!("mappo_task: {msg}");
        std::process::exit(2);
    }
}
