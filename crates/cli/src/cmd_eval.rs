//! `chrono eval --task T`: fine-tune a pre-trained checkpoint (META or DR) or random weights
//! (the RANDOM baseline) on task T, evaluating at step 0 and every few episodes.
//! `chrono eval --resume RUN_DIR` continues a fine-tuning run from its newest saved state.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use chrono_maddpg::Maddpg;
use chrono_meta::{stream, EvalRow, Reporter, Stream, TrainState};

use crate::cmd_train::{write_references, CHECKPOINT, TRAIN_CSV_HEADER};
use crate::config;
use crate::progress;
use crate::rundir::{self, CsvLog, RUNS};
use crate::state;
use crate::training::{drive, exit_stopped, Ending, RunReporter};
use crate::usage::{checkpoint_error, Usage};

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
    /// Save the whole training state every N episodes, keeping the last 3; 0 = only before the
    /// first and when stopped (overrides finetune.checkpoint-every). A finished run keeps none.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the fine-tuning run in RUN_DIR exactly where its newest saved state left it.
    #[arg(long, value_name = "RUN_DIR")]
    resume: Option<PathBuf>,
    /// Test hook: stop as if interrupted (SIGINT) after N episodes.
    #[arg(long, hide = true)]
    stop_after: Option<u64>,
}

/// The fine-tuning seed without `--seed`: fixed, as `chrono train` takes `run.seed` from its
/// config, so that one command always gives the same run.
pub const DEFAULT_SEED: u64 = 1;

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
    crate::signals::install();
    if let Some(dir) = a.resume.clone() {
        return resume(&dir, &a);
    }
    let task = a.task.context("--task or --resume is required")?;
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
        if p.is_dir() {
            let hint = p.join(CHECKPOINT);
            let hint = if hint.is_file() { format!(": pass {}", hint.display()) } else { String::new() };
            return Err(
                Usage(format!("--checkpoint {}: is a directory, not a checkpoint file{hint}", p.display())).into()
            );
        }
        if !p.is_file() {
            return Err(Usage(format!("--checkpoint {}: no such file", p.display())).into());
        }
    }
    // The config: explicit, else the checkpoint's run config, else defaults.
    let cfg_path = a.config.clone().or_else(|| {
        checkpoint.as_ref().and_then(|c| c.parent()).map(|d| d.join("config.toml")).filter(|p| p.is_file())
    });
    // Flags are overrides too, named as the user typed them in an error.
    // The fine-tuning run's seed is its own, not the pre-training's.
    let seed = a.seed.unwrap_or(DEFAULT_SEED);
    let mut flags = vec![(format!("--seed {seed}"), format!("run.seed={seed}"))];
    flags.push((format!("--task {task}"), format!("tasks.task={task}")));
    if let Some(e) = a.episodes {
        flags.push((format!("--episodes {e}"), format!("finetune.episodes={e}")));
    }
    if let Some(e) = a.eval_every {
        flags.push((format!("--eval-every {e}"), format!("finetune.eval-every={e}")));
    }
    if let Some(n) = a.checkpoint_every {
        flags.push((format!("--checkpoint-every {n}"), format!("finetune.checkpoint-every={n}")));
    }
    let r = match &cfg_path {
        Some(p) => config::load_with_flags(p, &a.sets, &flags),
        None => config::parse_with_flags("(defaults)", "", &a.sets, &flags),
    }?
    .for_finetuning();
    let seed = r.cfg.run.seed.expect("seed set above");
    let n = r.cfg.env.agents;
    let mut env = r.env.init(r.task)?;
    let maddpg = match &checkpoint {
        Some(p) => {
            // An observation of another size (env.context, env.goal-direction) is a config
            // mismatch, not a corrupt file: say which keys decide it.
            if let Ok((_, d, _)) = chrono_maddpg::read_dims(p) {
                if d != env.obs_dim() {
                    return Err(Usage(format!(
                        "--checkpoint {}: its actors read {d} floats per agent, the config's observation has {} \
                         (env.context = {:?}, env.goal-direction = {}): use the config the checkpoint was trained with",
                        p.display(),
                        env.obs_dim(),
                        r.cfg.env.context,
                        r.cfg.env.goal_direction
                    ))
                    .into());
                }
            }
            Maddpg::load(&r.cfg.maddpg, p, n, env.obs_dim()).map_err(|e| checkpoint_error("--checkpoint", e))?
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
    let dir = rundir::create(a.out.as_deref(), &format!("{name}__eval-task{task}"), seed, &toml_text)?;
    write_references(&dir, &mut env, &[r.task], &r.cfg.eval, &r.planner)?;
    let learner = chrono_meta::finetune_learner(maddpg, &r.cfg.schedule, &r.cfg.finetune)?;
    let state = TrainState::train(learner, seed);
    let file = format!("eval-task{task}.csv");
    let csv = CsvLog::create(&dir.join(&file), TRAIN_CSV_HEADER)?;
    eprintln!("run directory: {} (seed {seed})", dir.display());
    go(&a, &r, &dir, &source, state, csv, None, r.cfg.finetune.checkpoint_every)
}

/// The fine-tuning CSV of a run directory (`eval-task<T>.csv`) and its task.
fn eval_csv(dir: &Path) -> Option<(PathBuf, usize)> {
    std::fs::read_dir(dir).ok()?.flatten().find_map(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        let t = name.strip_prefix("eval-task")?.strip_suffix(".csv")?.parse().ok()?;
        Some((e.path(), t))
    })
}

/// `chrono eval --resume DIR`.
fn resume(dir: &Path, a: &Args) -> Result<()> {
    let _lock = rundir::claim(dir)?;
    let cfg_path = rundir::run_config(dir)?;
    let Some((csv_path, task)) = eval_csv(dir) else {
        let hint = if dir.join("train.csv").is_file() {
            "a training run: use chrono train --resume"
        } else {
            "not a fine-tuning run (no eval-task<T>.csv)"
        };
        return Err(Usage(format!("--resume {}: {hint}", dir.display())).into());
    };
    if rundir::finished(dir) {
        return Ok(());
    }
    let r = config::load(&cfg_path, &[])?.for_finetuning();
    if r.cfg.tasks.task != Some(task) {
        return Err(Usage(format!(
            "--resume {}: {} is for task {task}, its config.toml for task {}",
            dir.display(),
            csv_path.display(),
            r.cfg.tasks.task.map(|t| t.to_string()).unwrap_or_else(|| "(none)".into())
        ))
        .into());
    }
    let env = r.env.init(r.task)?;
    let spec = spec(&r, env.obs_dim());
    state::clean_partial(dir);
    let (st, h, at) = state::load_newest(dir, &spec)?.with_context(|| {
        format!("{}: no saved state (the run stopped before its first one); start it again", dir.display())
    })?;
    eprintln!("resuming {} from {} ({} episodes done)", dir.display(), at.display(), st.done);
    let csv = CsvLog::resume(&csv_path, TRAIN_CSV_HEADER, h.csv_rows)?;
    let source = std::fs::read_to_string(&cfg_path)
        .ok()
        .and_then(|t| t.lines().next().and_then(|l| l.strip_prefix("# fine-tuning from ")).map(str::to_string))
        .unwrap_or_else(|| "the saved state".into());
    let every = a.checkpoint_every.unwrap_or(r.cfg.finetune.checkpoint_every);
    let done = st.done;
    go(a, &r, dir, &source, st, csv, Some((done, at)), every)
}

fn spec(r: &config::Resolved, obs_dim: usize) -> state::Spec<'_> {
    state::Spec {
        maddpg: &r.cfg.maddpg,
        schedule: &r.cfg.schedule,
        n_agents: r.cfg.env.agents,
        obs_dim,
        command: "eval",
        kind: "finetune",
    }
}

/// Fine-tune from `state` to the end (or a stop), then write the checkpoint and the summary.
#[allow(clippy::too_many_arguments)]
fn go(
    a: &Args,
    r: &config::Resolved,
    dir: &Path,
    source: &str,
    mut state: TrainState,
    csv: CsvLog,
    saved: Option<(u64, PathBuf)>,
    every: u64,
) -> Result<()> {
    let start = Instant::now();
    let total = r.cfg.finetune.episodes;
    let task = r.cfg.tasks.task.unwrap_or_default();
    let mut rep = RunReporter {
        csv,
        bar: progress::bar(total, "episodes"),
        start,
        last: f64::NAN,
        dir: dir.to_path_buf(),
        header: state::Header { command: "eval".into(), kind: "finetune".into(), csv_rows: 0 },
        every,
        total,
        stop_after: a.stop_after,
        saved,
        done: 0,
        stopped: None,
        bad_row: false,
    };
    rep.bar.set_position(state.done);
    let env = r.env.init(r.task)?;
    let spec = spec(r, env.obs_dim());
    let load = |d: &Path| state::load(d, &spec).map(|(s, _)| s);
    let run = |st: &mut TrainState, rep: &mut dyn Reporter| -> chrono_meta::Result<EvalRow> {
        let mut env = env.clone();
        chrono_meta::finetune_from(st, &mut env, r.task, &r.cfg.finetune, &r.cfg.eval, rep)
    };
    let last = match drive(&mut rep, &mut state, &load, &run)? {
        Ending::Finished(last) => last,
        Ending::Stopped(sig) => {
            exit_stopped(sig, "eval", dir, state.done, "episodes", rep.saved.as_ref().map(|(_, d)| d.as_path()))
        }
    };
    state.trained().save(dir.join(CHECKPOINT))?;
    state::remove_all(dir)?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "fine-tuned {source} on task {} for {} episodes ({} env steps, {} updates) in {:.1} s: eval return {:.2} +- {:.2} {}; {}",
        task,
        last.episodes,
        last.env_steps,
        last.updates,
        secs,
        last.eval.mean,
        last.eval.ci95,
        crate::training::yardsticks(dir, &dir.join(format!("eval-task{task}.csv")), true),
        dir.join(format!("eval-task{task}.csv")).display()
    );
    Ok(())
}
