//! `chrono eval --task T`: fine-tune a pre-trained checkpoint (META or DR) or random weights
//! (the RANDOM baseline) on task T, evaluating at step 0 and every few episodes.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use chrono_maddpg::Maddpg;
use chrono_meta::{stream, Stream};

use crate::cmd_train::{write_references, CsvReporter, CHECKPOINT, TRAIN_CSV_HEADER};
use crate::config;
use crate::progress;
use crate::rundir::{self, CsvLog, RUNS};
use crate::usage::{arg_error, Usage};

/// Arguments of `chrono eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The test task to fine-tune on (catalogue index).
    #[arg(long)]
    task: usize,
    /// Checkpoint to start from (default: the newest training run under runs/).
    #[arg(long, conflicts_with = "init")]
    checkpoint: Option<PathBuf>,
    /// `random`: start from fresh random weights (the RANDOM baseline).
    #[arg(long, value_parser = ["random"])]
    init: Option<String>,
    /// Fine-tuning episodes (overrides finetune.episodes; default 400).
    #[arg(long)]
    episodes: Option<u64>,
    /// Episodes between evaluations (overrides finetune.eval-every; default 5).
    #[arg(long)]
    eval_every: Option<u64>,
    /// Seed of the fine-tuning run (default: drawn and recorded).
    #[arg(long)]
    seed: Option<u64>,
    /// Config (default: the checkpoint's run config.toml, or built-in defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override any config value: --set schedule.updates=2 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Run directory (default: runs/<name>__eval-task<T>__s<seed>__<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The newest `runs/*/checkpoint.safetensors` of a training run (by modification time).
fn newest_checkpoint(runs: &Path) -> Option<PathBuf> {
    let mut best: Option<(std::time::SystemTime, PathBuf)> = None;
    for e in std::fs::read_dir(runs).ok()?.flatten() {
        let dir = e.path();
        let ck = dir.join(CHECKPOINT);
        // Training runs have a train.csv; fine-tuning runs are not starting points.
        if !dir.join("train.csv").exists() {
            continue;
        }
        if let Ok(t) = std::fs::metadata(&ck).and_then(|m| m.modified()) {
            if best.as_ref().is_none_or(|(bt, _)| t > *bt) {
                best = Some((t, ck));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// Run `chrono eval`.
pub fn run(a: Args) -> Result<()> {
    let checkpoint = match (&a.checkpoint, &a.init) {
        (Some(p), _) => Some(p.clone()),
        (None, Some(_)) => None,
        (None, None) => {
            let p = newest_checkpoint(Path::new(RUNS)).ok_or_else(|| {
                Usage(format!(
                    "no training run with a {CHECKPOINT} under {RUNS}/: train first (chrono train --config configs/meta.toml), or pass --checkpoint PATH or --init random"
                ))
            })?;
            eprintln!("using the newest training run: {}", p.display());
            Some(p)
        }
    };
    if let Some(p) = &checkpoint {
        if !p.is_file() {
            return Err(Usage(format!("--checkpoint {}: no such file", p.display())).into());
        }
    }
    // The config: explicit, else the checkpoint's run config, else defaults.
    let cfg_path = a.config.clone().or_else(|| {
        checkpoint.as_ref().and_then(|c| c.parent()).map(|d| d.join("config.toml")).filter(|p| p.is_file())
    });
    let mut sets = a.sets.clone();
    // The fine-tuning run's seed is its own, not the pre-training's.
    sets.push(format!("run.seed={}", a.seed.unwrap_or_else(rundir::fresh_seed)));
    sets.push(format!("tasks.task={}", a.task));
    if let Some(e) = a.episodes {
        sets.push(format!("finetune.episodes={e}"));
    }
    if let Some(e) = a.eval_every {
        sets.push(format!("finetune.eval-every={e}"));
    }
    let r = match &cfg_path {
        Some(p) => config::load(p, &sets),
        None => config::parse("(defaults)", "", &sets),
    }
    .map_err(|e| {
        // A bad --task is the user's argument, not the config's.
        let msg = format!("{e:#}");
        if msg.contains("tasks.task = ") {
            arg_error("task", msg.split("tasks.").nth(1).unwrap_or(&msg))
        } else {
            e
        }
    })?;
    let seed = r.cfg.run.seed.expect("seed set above");
    let n = r.cfg.env.agents;
    let mut env = r.env.init(r.task)?;
    let maddpg = match &checkpoint {
        Some(p) => {
            Maddpg::load(&r.cfg.maddpg, p, n, env.obs_dim()).with_context(|| format!("--checkpoint {}", p.display()))?
        }
        None => r.cfg.maddpg.init(n, env.obs_dim(), &mut stream(seed, Stream::Init, 0))?,
    };
    let source = checkpoint.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "random".into());
    let name = match &checkpoint {
        Some(p) => p
            .parent()
            .and_then(|d| d.file_name())
            .map(|s| s.to_string_lossy().split("__").next().unwrap_or("run").to_string())
            .unwrap_or_else(|| "run".into()),
        None => "random".into(),
    };
    let mut toml_text = toml::to_string(&r.cfg).context("serialize the resolved config")?;
    toml_text.insert_str(0, &format!("# fine-tuning from {source}\n"));
    let dir = rundir::create(a.out.as_deref(), &format!("{name}__eval-task{}", a.task), seed, &toml_text)?;
    write_references(&dir, &mut env, &[r.task], &r.cfg.eval, r.cfg.env.beta)?;
    let start = Instant::now();
    let file = format!("eval-task{}.csv", a.task);
    let mut rep = CsvReporter {
        csv: CsvLog::create(&dir.join(&file), TRAIN_CSV_HEADER)?,
        bar: progress::bar(r.cfg.finetune.episodes, "episodes"),
        start,
        last: f64::NAN,
    };
    eprintln!("run directory: {}", dir.display());
    let result =
        chrono_meta::finetune(maddpg, &r.cfg.schedule, &mut env, r.task, &r.cfg.finetune, &r.cfg.eval, seed, &mut rep);
    rep.bar.finish_and_clear();
    rep.csv.sync()?;
    let (learner, last) = result?;
    learner.maddpg.save(dir.join(CHECKPOINT))?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "fine-tuned {source} on task {} for {} episodes ({} env steps, {} updates) in {:.1} s: eval return {:.2} +- {:.2}; {}",
        a.task,
        last.episodes,
        last.env_steps,
        last.updates,
        secs,
        last.eval.mean,
        last.eval.ci95,
        dir.join(file).display()
    );
    Ok(())
}
