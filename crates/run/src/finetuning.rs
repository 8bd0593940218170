//! A `chrono eval --task T` run: fine-tune a pre-trained checkpoint (META or DR) or fresh
//! random weights (the RANDOM baseline) on task T with `[finetune]`, evaluating at step 0 and
//! every few episodes; resumable like a training run, through the same driver.
use std::path::{Path, PathBuf};

use chrono_maddpg::Maddpg;
use chrono_meta::{stream, EvalRow, Reporter, Stream, TrainState};

use crate::config::Resolved;
use crate::csv_log::CsvLog;
use crate::dir::{self, RunKind, CHECKPOINT, CONFIG, RUNS};
use crate::driver::{self, Ending, Job, Unit};
use crate::error::{checkpoint_error, Error, Result};
use crate::state::{self, Header};

/// The fine-tuning seed when none is given: fixed, as `chrono train` takes `run.seed` from its
/// config, so that one command always gives the same run.
pub const DEFAULT_SEED: u64 = 1;

/// Where a fine-tuning starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Start {
    /// A pre-trained checkpoint.
    Checkpoint(PathBuf),
    /// Fresh random weights from the run's init stream (RANDOM).
    Random,
}

/// The first line of a fine-tuning run's config.toml, naming where it started.
const SOURCE_LINE: &str = "# fine-tuning from ";

impl Start {
    /// The newest training run's checkpoint under `runs/` (by modification time), when no
    /// start is named; a usage error saying what to do when there is none.
    pub fn newest() -> Result<Start> {
        let p = newest_checkpoint(Path::new(RUNS)).ok_or_else(|| {
            Error::Usage(format!(
                "no training run with a {CHECKPOINT} under {RUNS}/: train first (chrono train --config configs/meta.toml), or pass --checkpoint PATH or --init random"
            ))
        })?;
        eprintln!("using the newest training run: {}", p.display());
        Ok(Start::Checkpoint(p))
    }

    /// A checkpoint named by `--checkpoint`, checked to be a file.
    pub fn checkpoint(p: &Path) -> Result<Start> {
        if p.is_dir() {
            let hint = p.join(CHECKPOINT);
            let hint = if hint.is_file() { format!(": pass {}", hint.display()) } else { String::new() };
            return Err(Error::Usage(format!(
                "--checkpoint {}: is a directory, not a checkpoint file{hint}",
                p.display()
            )));
        }
        if !p.is_file() {
            return Err(Error::Usage(format!("--checkpoint {}: no such file", p.display())));
        }
        Ok(Start::Checkpoint(p.to_path_buf()))
    }

    /// The config a fine-tuning from here reads when none is given: the checkpoint's run
    /// config.toml, if there is one (else the built-in defaults).
    pub fn run_config(&self) -> Option<PathBuf> {
        match self {
            Start::Checkpoint(c) => c.parent().map(|d| d.join(CONFIG)).filter(|p| p.is_file()),
            Start::Random => None,
        }
    }

    fn source(&self) -> String {
        match self {
            Start::Checkpoint(p) => p.display().to_string(),
            Start::Random => "random".into(),
        }
    }

    /// The run directory's name prefix: the pre-training run's name, or `random`.
    fn name(&self) -> String {
        match self {
            Start::Checkpoint(p) => p
                .parent()
                .and_then(|d| d.file_name())
                .map(|s| s.to_string_lossy().split("__").next().unwrap_or("run").to_string())
                .unwrap_or_else(|| "run".into()),
            Start::Random => "random".into(),
        }
    }
}

/// The newest `runs/*/checkpoint.safetensors` of a training run (by modification time).
fn newest_checkpoint(runs: &Path) -> Option<PathBuf> {
    let mut best: Option<(std::time::SystemTime, PathBuf)> = None;
    for e in std::fs::read_dir(runs).ok()?.flatten() {
        let dir = e.path();
        let ck = dir.join(CHECKPOINT);
        // Training runs have a train.csv; fine-tuning runs are not starting points.
        if RunKind::of(&dir) != Some(RunKind::Training) {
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

/// A finished or stopped fine-tuning run.
pub struct Outcome {
    /// Its run directory.
    pub dir: PathBuf,
    /// Its learning curve.
    pub curve: PathBuf,
    /// The task.
    pub task: usize,
    /// Where it started (a checkpoint path or `random`).
    pub source: String,
    /// How it ended; `None` when a resumed run had already finished.
    pub ending: Option<Ending>,
}

fn spec(r: &Resolved, obs_dim: usize) -> state::Spec<'_> {
    state::Spec {
        maddpg: &r.cfg.maddpg,
        schedule: &r.cfg.schedule,
        n_agents: r.cfg.env.agents,
        obs_dim,
        command: "eval",
        kind: "finetune",
    }
}

/// Start fine-tuning `start` with `r` (already [`Resolved::for_finetuning`], its `run.seed`
/// and `tasks.task` set) in `out` or a new directory under `runs/`.
pub fn start(r: &Resolved, from: &Start, out: Option<&Path>, stop_after: Option<u64>) -> Result<Outcome> {
    let seed = r.cfg.run.seed.unwrap_or(DEFAULT_SEED);
    let task = r.cfg.tasks.task.unwrap_or_default();
    let n = r.cfg.env.agents;
    let mut env = r.env.init(r.task)?;
    let maddpg = match from {
        Start::Checkpoint(p) => {
            // An observation of another size (env.context, env.goal-direction) is a config
            // mismatch, not a corrupt file: say which keys decide it.
            if let Ok((_, d, _)) = chrono_maddpg::read_dims(p) {
                if d != env.obs_dim() {
                    return Err(Error::Usage(format!(
                        "--checkpoint {}: its actors read {d} floats per agent, the config's observation has {} \
                         (env.context = \"{}\", env.goal-direction = {}): use the config the checkpoint was trained with",
                        p.display(),
                        env.obs_dim(),
                        r.cfg.env.context.name(),
                        r.cfg.env.goal_direction
                    )));
                }
            }
            Maddpg::load(&r.cfg.maddpg, p, n, env.obs_dim()).map_err(|e| checkpoint_error("--checkpoint", e))?
        }
        Start::Random => r.cfg.maddpg.init(n, env.obs_dim(), &mut stream(seed, Stream::Init, 0))?,
    };
    let source = from.source();
    let mut toml_text = toml::to_string(&r.cfg).map_err(|e| crate::fault!("serialize the resolved config: {e}"))?;
    toml_text.insert_str(0, &format!("{SOURCE_LINE}{source}\n"));
    let dir = dir::create(out, &format!("{}__eval-task{task}", from.name()), seed, &toml_text)?;
    eprintln!("{}", crate::references::write(&dir, &mut env, &[r.task], &r.cfg.eval, &r.planner)?);
    let learner = chrono_meta::finetune_learner(maddpg, &r.cfg.schedule, &r.cfg.finetune)?;
    let state = TrainState::train(learner, seed);
    let curve = dir.join(dir::finetune_csv(task));
    let csv = CsvLog::create(&curve, &Unit::Episodes.header())?;
    eprintln!("run directory: {} (seed {seed})", dir.display());
    let ending = go(r, &dir, state, csv, None, r.cfg.finetune.checkpoint_every, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, ending: Some(ending) })
}

/// Continue the fine-tuning run in `dir` from its newest saved state; `every` overrides its
/// `finetune.checkpoint-every`.
pub fn resume(dir: &Path, every: Option<u64>, stop_after: Option<u64>) -> Result<Outcome> {
    let _lock = dir::claim(dir)?;
    let cfg_path = dir::run_config(dir)?;
    let task = match RunKind::of(dir) {
        Some(RunKind::FineTuning { task }) => task,
        Some(RunKind::Training) => {
            return Err(Error::Usage(format!("--resume {}: a training run: use chrono train --resume", dir.display())))
        }
        None => {
            return Err(Error::Usage(format!(
                "--resume {}: not a fine-tuning run (no eval-task<T>.csv)",
                dir.display()
            )))
        }
    };
    let curve = dir.join(dir::finetune_csv(task));
    let text = std::fs::read_to_string(&cfg_path).unwrap_or_default();
    let source = text.lines().next().and_then(|l| l.strip_prefix(SOURCE_LINE)).unwrap_or("the saved state").to_string();
    if dir::finished(dir) {
        return Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, ending: None });
    }
    let r = crate::config::load(&cfg_path, &[], &[])?.for_finetuning();
    if r.cfg.tasks.task != Some(task) {
        return Err(Error::Usage(format!(
            "--resume {}: {} is for task {task}, its config.toml for task {}",
            dir.display(),
            curve.display(),
            r.cfg.tasks.task.map(|t| t.to_string()).unwrap_or_else(|| "(none)".into())
        )));
    }
    let env = r.env.init(r.task)?;
    state::clean_partial(dir);
    let (st, h, at) = state::load_newest(dir, &spec(&r, env.obs_dim()))?.ok_or_else(|| {
        crate::fault!("{}: no saved state (the run stopped before its first one); start it again", dir.display())
    })?;
    eprintln!("resuming {} from {} ({} episodes done)", dir.display(), at.display(), st.done);
    let csv = CsvLog::resume(&curve, &Unit::Episodes.header(), h.csv_rows)?;
    let done = st.done;
    let every = every.unwrap_or(r.cfg.finetune.checkpoint_every);
    let ending = go(&r, dir, st, csv, Some((done, at)), every, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, ending: Some(ending) })
}

/// Fine-tune from `state` to the end (or a stop).
fn go(
    r: &Resolved,
    dir: &Path,
    state: TrainState,
    csv: CsvLog,
    saved: Option<(u64, PathBuf)>,
    every: u64,
    stop_after: Option<u64>,
) -> Result<Ending> {
    let env = r.env.init(r.task)?;
    let protocol = |st: &mut TrainState, rep: &mut dyn Reporter| -> chrono_meta::Result<EvalRow> {
        let mut env = env.clone();
        chrono_meta::finetune_from(st, &mut env, r.task, &r.cfg.finetune, &r.cfg.eval, rep)
    };
    let job = Job {
        dir,
        header: Header { command: "eval".into(), kind: "finetune".into(), csv_rows: 0 },
        unit: Unit::Episodes,
        total: r.cfg.finetune.episodes,
        every,
        stop_after,
        spec: spec(r, env.obs_dim()),
        protocol: &protocol,
    };
    driver::run(&job, state, csv, saved)
}
