//! `chrono train --config FILE`: train MADDPG on one task (`run.kind = "maddpg"`), or pre-train
//! on the training tasks with domain randomization (`"dr"`) or Reptile-MADDPG (`"meta"`), or
//! train MAPPO (`run.learner = "mappo"`) on one task (counted in PPO iterations) or pre-train it
//! by META / DR (counted in epochs), writing
//! a run directory with the resolved config, `train.csv`, `references.csv`, saved training
//! states (`state/`, every `--checkpoint-every` units) and a checkpoint.
//! `chrono train --resume RUN_DIR` continues a run from its newest saved state, exactly.
use std::path::PathBuf;

use anyhow::{Context, Result};
use chrono_run::driver::{yardsticks, Ending};
use chrono_run::{config, dir, training, Flag};

/// Arguments of `chrono train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The TOML config (see configs/).
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Run seed (overrides run.seed).
    #[arg(long, conflicts_with = "resume")]
    seed: Option<u64>,
    /// Training episodes (overrides train.episodes).
    #[arg(long, conflicts_with = "resume")]
    episodes: Option<u64>,
    /// Pre-training epochs (overrides pretrain.epochs).
    #[arg(long, conflicts_with = "resume")]
    epochs: Option<u64>,
    /// Run directory (default: runs/<config>__s<seed>__<UTC time>).
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Override any config value: --set env.beta=1.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    sets: Vec<String>,
    /// Save the whole training state every N episodes (maddpg), epochs (dr, meta) or PPO
    /// iterations (learner mappo), keeping the last 3; 0 = only before the first and when
    /// stopped (overrides train.checkpoint-every / pretrain.checkpoint-every /
    /// mappo-train.checkpoint-every). A finished run keeps none.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the run in RUN_DIR exactly where its newest saved state left it (its config,
    /// seed and CSV; rows written after that state are dropped).
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "config")]
    resume: Option<PathBuf>,
    /// Test hook: stop as if interrupted (SIGINT) after N units.
    #[arg(long, hide = true)]
    stop_after: Option<u64>,
}

impl Args {
    /// The flags that set config values, typed.
    fn flags(&self) -> Vec<Flag> {
        let mut flags = Vec::new();
        if let Some(s) = self.seed {
            flags.push(Flag::new(format!("--seed {s}"), &["run.seed"], move |c| c.run.seed = Some(s)));
        }
        if let Some(e) = self.episodes {
            flags.push(Flag::new(format!("--episodes {e}"), &["train.episodes"], move |c| c.train.episodes = e));
        }
        if let Some(e) = self.epochs {
            flags.push(Flag::new(format!("--epochs {e}"), &["pretrain.epochs"], move |c| c.pretrain.epochs = e));
        }
        if let Some(n) = self.checkpoint_every {
            let keys = ["train.checkpoint-every", "pretrain.checkpoint-every", "mappo-train.checkpoint-every"];
            flags.push(Flag::new(format!("--checkpoint-every {n}"), &keys, move |c| {
                c.train.checkpoint_every = n;
                c.pretrain.checkpoint_every = n;
                c.mappo_train.checkpoint_every = n;
            }));
        }
        flags
    }
}

/// Run `chrono train`.
pub fn run(a: Args) -> Result<()> {
    chrono_run::signals::install();
    let outcome = match &a.resume {
        Some(dir) => training::resume(dir, a.checkpoint_every, a.stop_after)?,
        None => {
            let path = a.config.clone().context("--config or --resume is required")?;
            let mut r = config::load(&path, &a.sets, &a.flags())?;
            r.cfg.run.seed.get_or_insert_with(dir::fresh_seed);
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            let name = r.cfg.run.name.clone().or(stem).unwrap_or_else(|| "run".into());
            training::start(&r, &name, a.out.as_deref(), a.stop_after)?
        }
    };
    let dir = &outcome.dir;
    match outcome.ending {
        None => Ok(()),
        Some(Ending::Stopped { signal, done, saved }) => {
            crate::exit_stopped(signal, "train", dir, done, outcome.unit, saved.as_deref())
        }
        Some(Ending::NotStarted { signal, removed }) => crate::exit_not_started(signal, dir, removed),
        Some(Ending::Finished { last, secs, env_steps }) => {
            let fields = [
                last.episodes.to_string(),
                outcome.unit.name().to_string(),
                last.env_steps.to_string(),
                last.updates.to_string(),
                format!("{secs:.1}"),
                format!("{:.0}", env_steps as f64 / secs),
                format!("{:.0}", last.updates as f64 / secs),
                format!("{:.2}", last.eval.mean),
                format!("{:.2}", last.eval.ci95),
                yardsticks(dir, &dir.join(dir::TRAIN_CSV), false),
                dir.display().to_string(),
            ];
            println!("{}", crate::summary::fill(crate::summary::TRAIN, &fields));
            Ok(())
        }
    }
}
