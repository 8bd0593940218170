//! `chrono rollout`: play episodes and write a per-step trace.
use std::path::PathBuf;

use anyhow::Result;
use chrono_env::rollout::rollout_rngs;
use chrono_env::Rollout;
use chrono_run::error::output_error;
use chrono_run::policies::PolicyName;
use chrono_run::signals;
use chrono_run::trace::Trace;

use crate::args::{parse_policy, PlannerArgs, WorldArgs};
use crate::usage::Usage;

/// Arguments of `chrono rollout`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task index in the catalogue (`chrono tasks` lists them).
    #[arg(long)]
    task: usize,
    /// Seed of the episode resets and of the policy's random draws.
    #[arg(long)]
    seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// random, zero, scripted, scripted-inferred (needs --context inferred), planner (the
    /// order-aware planner, an oracle of the dynamics; budget in --planner-*), or the path of a
    /// trained checkpoint.
    #[arg(long, default_value = "random", value_parser = parse_policy)]
    policy: PolicyName,
    #[command(flatten)]
    planner: PlannerArgs,
    /// --policy planner: the order (task index) it plans for; default --task. Another order is
    /// the planner planning for the wrong order.
    #[arg(long, value_name = "TASK")]
    planner_task: Option<usize>,
    #[command(flatten)]
    world: WorldArgs,
    /// Trace CSV to write.
    #[arg(long)]
    out: PathBuf,
}

/// Run `chrono rollout`.
pub fn run(a: Args) -> Result<()> {
    let mut env = a.world.env(a.task)?;
    if a.episodes == 0 {
        return Err(Usage("--episodes 0: must be at least 1".into()).into());
    }
    let mut policy = a.policy.build(&env, &a.planner.choice(a.world.agents, a.planner_task)?)?;
    // SIGINT / SIGTERM end the rollout between episodes, through the normal path out, so the
    // partial trace (a temp file beside --out) is removed and --out is left as it was.
    signals::install();
    let mut file = chrono_files::OutputFile::create(&a.out).map_err(|e| output_error("--out", e))?;
    let (mut env_rng, mut policy_rng) = rollout_rngs(a.seed);
    let mut trace = Trace::new(file.writer());
    let mut ro = Rollout::new(&env);
    let mut total = 0.0;
    for k in 0..a.episodes {
        if let Some(sig) = signals::received() {
            drop(trace);
            drop(file);
            eprintln!("stopped by {} after {k} episodes; --out {} not written", signals::name(sig), a.out.display());
            std::process::exit(signals::exit_code(sig));
        }
        total += ro.episode(&mut env, &mut policy, &mut trace, &mut env_rng, &mut policy_rng).team_return;
        if trace.failed() {
            break;
        }
    }
    if let Some(e) = trace.take_error() {
        return Err(anyhow::anyhow!("--out {}: write: {e}", a.out.display()));
    }
    file.commit().map_err(|e| output_error("--out", e))?;
    println!(
        "{} episodes of task {} ({} policy, beta {}): mean team return {:.4}; trace in {}",
        a.episodes,
        a.task,
        a.policy.name(),
        a.world.beta,
        total / a.episodes as f64,
        a.out.display()
    );
    Ok(())
}
