//! `chrono render`: draw one episode as an animated SVG or a GIF.
//!
//! The episode is the first one `chrono rollout` plays with the same `--task`, `--policy`,
//! `--seed`, `--beta` and `--agents`: the same env, policy and RNG streams, through the same
//! rollout loop, recorded by an observer.
use std::path::PathBuf;

use anyhow::{Context, Result};
use chrono_render::{Episode, Style};

use crate::args::{parse_policy, PlannerArgs, WorldArgs};
use crate::usage::Usage;
use chrono_env::rollout::rollout_rngs;

/// Arguments of `chrono render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task index in the catalogue (`chrono tasks` lists them).
    #[arg(long)]
    task: usize,
    /// random, zero, scripted, scripted-inferred, planner (budget in --planner-*), or the path
    /// of a trained checkpoint.
    #[arg(long, default_value = "random", value_parser = parse_policy)]
    policy: chrono_run::policies::PolicyName,
    #[command(flatten)]
    planner: PlannerArgs,
    /// --policy planner: the order (task index) it plans for; default --task.
    #[arg(long, value_name = "TASK")]
    planner_task: Option<usize>,
    /// Seed of the episode reset and of the policy's random draws (as `chrono rollout --seed`).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    world: WorldArgs,
    /// Width of the picture in pixels (160..=2000).
    #[arg(long, default_value_t = 480)]
    size: u32,
    /// The picture to write: `.svg` (animated, SMIL; a still shows the last step) or `.gif`.
    #[arg(long)]
    out: PathBuf,
}

/// What `--out` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Svg,
    Gif,
}

fn format_of(out: &std::path::Path) -> Result<Format> {
    match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("gif") => Ok(Format::Gif),
        _ => Err(Usage(format!("--out {}: must end in .svg or .gif", out.display())).into()),
    }
}

/// Run `chrono render`.
pub fn run(a: Args) -> Result<()> {
    let format = format_of(&a.out)?;
    let style = Style { size: a.size, ..Style::default() };
    if let Err(e) = style.validate() {
        let allowed = e.to_string().split_once(": ").map_or(String::new(), |(_, rest)| rest.to_string());
        return Err(Usage(format!("--size {}: {allowed}", a.size)).into());
    }
    let mut env = a.world.env(a.task)?;
    let mut policy = a.policy.build(&env, &a.planner.choice(a.world.agents, a.planner_task)?)?;
    let (mut env_rng, mut policy_rng) = rollout_rngs(a.seed);
    let mut ep = Episode::record(&mut env, &mut policy, &mut env_rng, &mut policy_rng)
        .with_context(|| format!("task {} with the {} policy, seed {}", a.task, a.policy, a.seed))?;
    ep.title =
        format!("task {} (order {}) · {} · seed {}", a.task, chrono_render::order_text(&ep.task), a.policy, a.seed);
    let bytes = match format {
        Format::Svg => chrono_render::render_svg(&ep, &style).into_bytes(),
        Format::Gif => chrono_render::encode_gif(&ep, &style).context("--out: GIF")?,
    };
    chrono_run::error::write_output(&a.out, &bytes, "--out")?;
    let last = ep.frames.last().expect("a recorded episode has frames");
    println!(
        "{} steps of task {} ({} policy, beta {}, seed {}): team return {:.4}; drawn in {}",
        last.step,
        a.task,
        a.policy,
        a.world.beta,
        a.seed,
        last.team_return,
        a.out.display()
    );
    Ok(())
}
