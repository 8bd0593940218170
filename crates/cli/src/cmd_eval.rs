//! `chrono eval --task T`: fine-tune a pre-trained checkpoint (META or DR) or random weights
//! (the RANDOM baseline) on task T, evaluating at step 0 and every few episodes.
//! `chrono eval --resume RUN_DIR` continues a fine-tuning run from its newest saved state.
use std::path::PathBuf;

use anyhow::{Context, Result};
use chrono_run::driver::{yardsticks, Ending};
use chrono_run::finetuning::{self, Start, DEFAULT_SEED};
use chrono_run::{config, Flag};

/// Arguments of `chrono eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The task to fine-tune on (catalogue index; usually a test task, but any task is accepted,
    /// e.g. a validation order from the training split).
    #[arg(long, required_unless_present = "resume")]
    task: Option<usize>,
    /// Checkpoint to start from (default: the newest training run under runs/).
    #[arg(long, conflicts_with_all = ["init", "resume"])]
    checkpoint: Option<PathBuf>,
    /// `random`: start from fresh random weights (the RANDOM baseline).
    #[arg(long, value_parser = ["random"], conflicts_with = "resume")]
    init: Option<String>,
    /// Fine-tuning episodes (overrides finetune.episodes; default 400).
    #[arg(long, conflicts_with = "resume")]
    episodes: Option<u64>,
    /// Episodes between evaluations (overrides finetune.eval-every; default 5).
    #[arg(long, conflicts_with = "resume")]
    eval_every: Option<u64>,
    /// Seed of the fine-tuning run (default 1, so the same command gives the same CSV; recorded
    /// in the run's config.toml).
    #[arg(long, conflicts_with = "resume")]
    seed: Option<u64>,
    /// Config (default: the checkpoint's run config.toml, or built-in defaults).
    #[arg(long, conflicts_with = "resume")]
    config: Option<PathBuf>,
    /// Override any config value: --set schedule.updates=2 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    sets: Vec<String>,
    /// Run directory (default: runs/<name>__eval-task<T>__s<seed>__<UTC time>).
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Save the whole training state every N episodes (PPO iterations for learner mappo),
    /// keeping the last 3; 0 = only before the first and when stopped (overrides
    /// finetune.checkpoint-every / mappo-finetune.checkpoint-every). A finished run keeps none.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the fine-tuning run in RUN_DIR exactly where its newest saved state left it.
    #[arg(long, value_name = "RUN_DIR")]
    resume: Option<PathBuf>,
    /// Test hook: stop as if interrupted (SIGINT) after N episodes.
    #[arg(long, hide = true)]
    stop_after: Option<u64>,
}

impl Args {
    /// The flags that set config values, typed. The fine-tuning run's seed is its own, not
    /// the pre-training's.
    fn flags(&self, task: usize) -> Vec<Flag> {
        let seed = self.seed.unwrap_or(DEFAULT_SEED);
        let mut flags = vec![
            Flag::new(format!("--seed {seed}"), &["run.seed"], move |c| c.run.seed = Some(seed)),
            Flag::new(format!("--task {task}"), &["tasks.task"], move |c| c.tasks.task = Some(task)),
        ];
        if let Some(e) = self.episodes {
            flags.push(Flag::new(format!("--episodes {e}"), &["finetune.episodes"], move |c| c.finetune.episodes = e));
        }
        if let Some(e) = self.eval_every {
            let keys = ["finetune.eval-every"];
            flags.push(Flag::new(format!("--eval-every {e}"), &keys, move |c| c.finetune.eval_every = e));
        }
        if let Some(n) = self.checkpoint_every {
            let keys = ["finetune.checkpoint-every", "mappo-finetune.checkpoint-every"];
            flags.push(Flag::new(format!("--checkpoint-every {n}"), &keys, move |c| {
                c.finetune.checkpoint_every = n;
                c.mappo_finetune.checkpoint_every = n;
            }));
        }
        flags
    }
}

/// Run `chrono eval`.
pub fn run(a: Args) -> Result<()> {
    chrono_run::signals::install();
    let outcome = match &a.resume {
        Some(dir) => finetuning::resume(dir, a.checkpoint_every, a.stop_after)?,
        None => {
            let task = a.task.context("--task or --resume is required")?;
            let from = match (&a.checkpoint, &a.init) {
                (Some(p), _) => Start::checkpoint(p)?,
                (None, Some(_)) => Start::Random,
                (None, None) => Start::newest()?,
            };
            // The config: explicit, else the checkpoint's run config, else defaults.
            let r = match a.config.clone().or_else(|| from.run_config()) {
                Some(p) => config::load(&p, &a.sets, &a.flags(task)),
                None => config::parse("(defaults)", "", &a.sets, &a.flags(task)),
            }?
            .for_finetuning();
            finetuning::start(&r, &from, a.out.as_deref(), a.stop_after)?
        }
    };
    let dir = &outcome.dir;
    let from = outcome.source_label().to_string();
    match outcome.ending {
        None => Ok(()),
        Some(Ending::Stopped { signal, done, saved }) => {
            crate::exit_stopped(signal, "eval", dir, done, outcome.unit, saved.as_deref())
        }
        Some(Ending::NotStarted { signal, removed }) => crate::exit_not_started(signal, dir, removed),
        Some(Ending::Finished { last, secs, .. }) => {
            let fields = [
                from,
                outcome.task.to_string(),
                last.episodes.to_string(),
                outcome.unit.name().to_string(),
                last.env_steps.to_string(),
                last.updates.to_string(),
                format!("{secs:.1}"),
                format!("{:.2}", last.eval.mean),
                format!("{:.2}", last.eval.ci95),
                yardsticks(dir, &outcome.curve, true),
                outcome.curve.display().to_string(),
            ];
            println!("{}", crate::summary::fill(crate::summary::EVAL, &fields));
            Ok(())
        }
    }
}
