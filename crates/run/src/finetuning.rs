//! A `chrono eval --task T` run: fine-tune a pre-trained checkpoint (META or DR) or fresh
//! random weights (the RANDOM baseline) on task T with `[finetune]`, evaluating at step 0 and
//! every few episodes; resumable like a training run, through the same driver. With
//! `run.learner = "mappo"` the checkpoint is a MAPPO learner's and the budget is
//! `[mappo-finetune]`'s PPO iterations ([`crate::mappo_train`]); the fine-tuning starts from
//! zeroed Adam moments (the checkpoint's belong to its own training) and anneals the learning
//! rate over its own iterations.
use std::path::{Path, PathBuf};

use chrono_maddpg::Maddpg;
use chrono_mappo::Mappo;
use chrono_meta::{stream, EvalRow, Stream, TrainState};

use crate::config::{LearnerKind, Resolved};
use crate::csv_log::CsvLog;
use crate::dir::{self, RunKind, CHECKPOINT, CONFIG, RUNS};
use crate::driver::{self, Ending, Job, Protocol, Unit, Units};
use crate::error::{checkpoint_error, Error, Result};
use crate::mappo_state::MappoState;
use crate::references::References;
use crate::state::{self, Header, Saved};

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

/// The source [`Start::Random`] records after [`SOURCE_LINE`] (part of the pinned config.toml,
/// so it stays as it is; [`Outcome::source_label`] is what a reader sees).
const RANDOM_SOURCE: &str = "random";

/// How a status line names a run started from [`Start::Random`]: the paper's RANDOM baseline,
/// said so, since the references beside it include uniform random actions.
const RANDOM_SOURCE_LABEL: &str = "random weights (the RANDOM baseline)";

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
        if !p.exists() {
            return Err(Error::Usage(format!("--checkpoint {}: no such file", p.display())));
        }
        // A FIFO or a device is refused before it is opened (reading one could block for good).
        chrono_files::check_input(p, u64::MAX).map_err(|e| crate::error::output_error("--checkpoint", e))?;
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
            Start::Random => RANDOM_SOURCE.into(),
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
    /// What it counts (episodes for MADDPG, PPO iterations for MAPPO).
    pub unit: Unit,
    /// How it ended; `None` when a resumed run had already finished.
    pub ending: Option<Ending>,
}

impl Outcome {
    /// Where it started, for a status line: the checkpoint, or "random weights (the RANDOM
    /// baseline)" for [`Start::Random`].
    pub fn source_label(&self) -> &str {
        if self.source == RANDOM_SOURCE {
            RANDOM_SOURCE_LABEL
        } else {
            &self.source
        }
    }
}

fn spec(r: &Resolved, obs_dim: usize) -> state::Spec<'_, TrainState> {
    state::Spec::maddpg(&r.cfg.maddpg, &r.cfg.schedule, r.cfg.env.agents, obs_dim, "eval", "finetune")
}

/// The `kind` of a MAPPO fine-tuning run's states.
const MAPPO_KIND: &str = "mappo-finetune";

/// What a fine-tuning run counts, for `r`'s learner.
fn unit(r: &Resolved) -> Unit {
    match r.cfg.run.learner {
        LearnerKind::Maddpg => Unit::Episodes,
        LearnerKind::Mappo => Unit::Iterations,
    }
}

/// The MAPPO learner a fine-tuning starts from: the checkpoint's (its Adam moments zeroed) or
/// fresh weights from the run's init stream, exploring at `[mappo-finetune].log-std` when set.
fn mappo_start(r: &Resolved, from: &Start, seed: u64) -> Result<Mappo> {
    let n = r.cfg.env.agents;
    let d = r.env.scenario.obs_dim();
    let mut m = match from {
        Start::Checkpoint(p) => {
            let bytes = std::fs::read(p).map_err(|e| Error::Usage(format!("--checkpoint {}: {e}", p.display())))?;
            let mut m = Mappo::from_bytes(&r.cfg.mappo, &bytes, n, d)
                .map_err(|e| Error::Usage(format!("--checkpoint {}: {e}", p.display())))?;
            m.reset_optimizer();
            m
        }
        Start::Random => r.cfg.mappo.init(n, d, &mut stream(seed, Stream::Init, 0))?,
    };
    if let Some(ls) = r.cfg.mappo_finetune.log_std {
        m.set_log_std(ls as f32);
    }
    Ok(m)
}

/// Start fine-tuning `start` with `r` (already [`Resolved::for_finetuning`], its `run.seed`
/// and `tasks.task` set) in `out` or a new directory under `runs/`.
pub fn start(r: &Resolved, from: &Start, out: Option<&Path>, stop_after: Option<u64>) -> Result<Outcome> {
    let seed = r.cfg.run.seed.unwrap_or(DEFAULT_SEED);
    let task = r.cfg.tasks.task.unwrap_or_default();
    let n = r.cfg.env.agents;
    let mut env = r.env.init(r.task)?;
    if let Start::Checkpoint(p) = from {
        crate::checkpoints::check_learner("--checkpoint", p, r.cfg.run.learner)?;
    }
    let mappo = match r.cfg.run.learner {
        LearnerKind::Mappo => Some(mappo_start(r, from, seed)?),
        LearnerKind::Maddpg => None,
    };
    let maddpg = match from {
        _ if mappo.is_some() => None,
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
            Some(Maddpg::load(&r.cfg.maddpg, p, n, env.obs_dim()).map_err(|e| checkpoint_error("--checkpoint", e))?)
        }
        Start::Random => Some(r.cfg.maddpg.init(n, env.obs_dim(), &mut stream(seed, Stream::Init, 0))?),
    };
    let source = from.source();
    let mut toml_text = r.cfg.to_run_toml().map_err(|e| crate::fault!("serialize the resolved config: {e}"))?;
    toml_text.insert_str(0, &format!("{SOURCE_LINE}{source}\n"));
    let dir = dir::create(out, &format!("{}__eval-task{task}", from.name()), seed, &toml_text)?;
    match crate::references::write(&dir, &mut env, &[r.task], &r.cfg.eval, &r.planner)? {
        References::Written(line) => eprintln!("{line}"),
        References::Stopped(signal) => {
            let path = dir.to_path_buf();
            let removed = dir.discard();
            let ending = Some(Ending::NotStarted { signal, removed });
            let curve = path.join(dir::finetune_csv(task));
            return Ok(Outcome { dir: path, curve, task, source, unit: unit(r), ending });
        }
    }
    let curve = dir.join(dir::finetune_csv(task));
    let csv = CsvLog::create(&curve, &unit(r).header())?;
    eprintln!("run directory: {} (seed {seed})", dir.display());
    let ending = match (maddpg, mappo) {
        (Some(maddpg), _) => {
            let learner = chrono_meta::finetune_learner(maddpg, &r.cfg.schedule, &r.cfg.finetune)?;
            let state = TrainState::train(learner, seed);
            go(r, &dir, dir.pin(), state, csv, None, r.cfg.finetune.checkpoint_every, stop_after)?
        }
        (None, Some(mappo)) => {
            let state = MappoState::new(mappo, &r.env, r.task, seed)?;
            go(r, &dir, dir.pin(), state, csv, None, r.cfg.mappo_finetune.checkpoint_every, stop_after)?
        }
        (None, None) => return Err(crate::fault!("no learner to fine-tune")),
    };
    Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, unit: unit(r), ending: Some(ending) })
}

/// Continue the fine-tuning run in `dir` from its newest saved state; `every` overrides its
/// `finetune.checkpoint-every`.
pub fn resume(dir: &Path, every: Option<u64>, stop_after: Option<u64>) -> Result<Outcome> {
    let _lock = dir::claim(dir)?;
    let pin = state::pinned_config(dir)?;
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
    let text = String::from_utf8_lossy(&pin).into_owned();
    let source = text.lines().next().and_then(|l| l.strip_prefix(SOURCE_LINE)).unwrap_or("the saved state").to_string();
    if dir::finished(dir) {
        return Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, unit: Unit::Episodes, ending: None });
    }
    let r = crate::training::resolve_pin(dir, &pin)?.for_finetuning();
    if r.cfg.tasks.task != Some(task) {
        return Err(Error::Usage(format!(
            "--resume {}: {} is for task {task}, its config.toml for task {}",
            dir.display(),
            curve.display(),
            r.cfg.tasks.task.map(|t| t.to_string()).unwrap_or_else(|| "(none)".into())
        )));
    }
    state::clean_partial(dir);
    let ending = match r.cfg.run.learner {
        LearnerKind::Maddpg => {
            let every = every.unwrap_or(r.cfg.finetune.checkpoint_every);
            resume_with::<TrainState>(&r, dir, &pin, &curve, every, stop_after)?
        }
        LearnerKind::Mappo => {
            let every = every.unwrap_or(r.cfg.mappo_finetune.checkpoint_every);
            resume_with::<MappoState>(&r, dir, &pin, &curve, every, stop_after)?
        }
    };
    Ok(Outcome { dir: dir.to_path_buf(), curve, task, source, unit: unit(&r), ending: Some(ending) })
}

/// Continue the fine-tuning in `dir` from its newest state.
fn resume_with<S: Protocolled>(
    r: &Resolved,
    dir: &Path,
    pin: &[u8],
    curve: &Path,
    every: u64,
    stop_after: Option<u64>,
) -> Result<Ending> {
    let (st, h, at) = state::load_newest(dir, &S::spec(r)?)?.ok_or_else(|| {
        crate::fault!("{}: no saved state (the run stopped before its first one); start it again", dir.display())
    })?;
    let u = unit(r);
    eprintln!("resuming {} from {} ({} {} done)", dir.display(), at.display(), st.done(), u.name());
    let csv = CsvLog::resume(curve, &u.header(), h.csv_rows)?;
    let done = st.done();
    go(r, dir, pin, st, csv, Some((done, at)), every, stop_after)
}

/// A fine-tuning state with its learner's protocol and the spec its states load with.
trait Protocolled: Saved {
    /// The budget in units.
    fn total(r: &Resolved) -> u64;
    /// The `kind` of the states.
    fn kind() -> &'static str;
    /// The spec its states load with.
    fn spec(r: &Resolved) -> Result<state::Spec<'_, Self>>;
    /// The protocol.
    fn protocol(st: &mut Self, r: &Resolved, rep: &mut dyn Units<Self>) -> Result<EvalRow>;
}

impl Protocolled for TrainState {
    fn total(r: &Resolved) -> u64 {
        r.cfg.finetune.episodes
    }
    fn kind() -> &'static str {
        "finetune"
    }
    fn spec(r: &Resolved) -> Result<state::Spec<'_, Self>> {
        Ok(spec(r, r.env.init(r.task)?.obs_dim()))
    }
    fn protocol(st: &mut Self, r: &Resolved, rep: &mut dyn Units<Self>) -> Result<EvalRow> {
        let mut env = r.env.init(r.task)?;
        Ok(chrono_meta::finetune_from(st, &mut env, r.task, &r.cfg.finetune, &r.cfg.eval, rep)?)
    }
}

impl Protocolled for MappoState {
    fn total(r: &Resolved) -> u64 {
        r.cfg.mappo_finetune.iterations
    }
    fn kind() -> &'static str {
        MAPPO_KIND
    }
    fn spec(r: &Resolved) -> Result<state::Spec<'_, Self>> {
        Ok(crate::training::mappo_spec(r, "eval", MAPPO_KIND))
    }
    fn protocol(st: &mut Self, r: &Resolved, rep: &mut dyn Units<Self>) -> Result<EvalRow> {
        crate::mappo_train::train_from(st, &r.env, r.task, &r.cfg.mappo_finetune, &r.cfg.eval, rep)
    }
}

/// Fine-tune from `state` to the end (or a stop).
#[allow(clippy::too_many_arguments)]
fn go<S: Protocolled>(
    r: &Resolved,
    dir: &Path,
    pin: &[u8],
    state: S,
    csv: CsvLog,
    saved: Option<(u64, PathBuf)>,
    every: u64,
    stop_after: Option<u64>,
) -> Result<Ending> {
    let protocol = |st: &mut S, rep: &mut dyn Units<S>| S::protocol(st, r, rep);
    let protocol: &Protocol<'_, S> = &protocol;
    let job = Job {
        dir,
        pin,
        header: Header { command: "eval".into(), kind: S::kind().into(), csv_rows: 0 },
        unit: unit(r),
        total: S::total(r),
        every,
        stop_after,
        spec: S::spec(r)?,
        protocol,
    };
    driver::run(&job, state, csv, saved)
}
