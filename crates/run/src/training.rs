//! A `chrono train` run: single-task MADDPG (`run.kind = "maddpg"`), or pre-training on the
//! training tasks with domain randomization (`"dr"`) or Reptile-MADDPG (`"meta"`). Started
//! fresh ([`start`]) it claims a run directory, writes the resolved config, the references and
//! a first state; resumed ([`resume`]) it continues from the newest saved state, exactly.
//! Status lines go to stderr; the summary line is the caller's.
use std::path::{Path, PathBuf};

use chrono_env::{Env, Task};
use chrono_meta::{stream, EvalRow, Learner, Method, Reporter, Stream, TrainState};

use crate::config::{Kind, Resolved};
use crate::csv_log::CsvLog;
use crate::dir::{self, RunKind, TRAIN_CSV};
use crate::driver::{self, Ending, Job, Unit};
use crate::error::{Context, Error, Result};
use crate::state::{self, Header};

/// A finished or stopped training run.
pub struct Outcome {
    /// Its run directory.
    pub dir: PathBuf,
    /// What it counts.
    pub unit: Unit,
    /// How it ended; `None` when a resumed run had already finished.
    pub ending: Option<Ending>,
}

/// What a training run builds from its config (fresh or resumed alike).
struct Parts {
    n: usize,
    env: Env,
    tasks: Vec<Task>,
    unit: Unit,
    total: u64,
    every: u64,
    kind: &'static str,
}

impl Parts {
    fn new(r: &Resolved) -> Result<Self> {
        let n = r.cfg.env.agents;
        let env = r.env.init(r.task)?;
        let (tasks, unit, total, every) = match r.cfg.run.kind {
            Kind::Maddpg => (vec![r.task], Unit::Episodes, r.cfg.train.episodes, r.cfg.train.checkpoint_every),
            Kind::Dr | Kind::Meta => (
                r.split.train.iter().map(|&t| Task::from_index(n, t)).collect::<Result<_, _>>()?,
                Unit::Epochs,
                r.cfg.pretrain.epochs,
                r.cfg.pretrain.checkpoint_every,
            ),
        };
        Ok(Parts { n, env, tasks, unit, total, every, kind: r.cfg.run.kind.name() })
    }

    fn method(r: &Resolved) -> Method {
        if r.cfg.run.kind == Kind::Meta {
            Method::Meta
        } else {
            Method::Dr
        }
    }

    /// The state before the first unit: fresh weights from the init stream, empty replay.
    fn fresh(&self, r: &Resolved, seed: u64) -> Result<TrainState> {
        let maddpg = r.cfg.maddpg.init(self.n, self.env.obs_dim(), &mut stream(seed, Stream::Init, 0))?;
        let learner = Learner::new(maddpg, r.cfg.schedule.clone())?;
        Ok(match r.cfg.run.kind {
            Kind::Maddpg => TrainState::train(learner, seed),
            Kind::Dr | Kind::Meta => TrainState::pretrain(Self::method(r), learner, self.tasks.len(), seed),
        })
    }

    fn spec<'a>(&'a self, r: &'a Resolved) -> state::Spec<'a> {
        state::Spec {
            maddpg: &r.cfg.maddpg,
            schedule: &r.cfg.schedule,
            n_agents: self.n,
            obs_dim: self.env.obs_dim(),
            command: "train",
            kind: self.kind,
        }
    }

    /// Drive the run from `state`.
    fn go(
        &self,
        r: &Resolved,
        dir: &Path,
        state: TrainState,
        csv: CsvLog,
        saved: Option<(u64, PathBuf)>,
        stop_after: Option<u64>,
    ) -> Result<Ending> {
        let method = Self::method(r);
        let protocol = |st: &mut TrainState, rep: &mut dyn Reporter| -> chrono_meta::Result<EvalRow> {
            let mut env = self.env.clone();
            let (tasks, eval) = (&self.tasks, &r.cfg.eval);
            match r.cfg.run.kind {
                Kind::Maddpg => chrono_meta::train_from(st, &mut env, tasks, tasks, &r.cfg.train, eval, rep),
                Kind::Dr | Kind::Meta => {
                    chrono_meta::pretrain_from(method, st, &env, tasks, &r.cfg.pretrain, eval, rep)
                }
            }
        };
        let job = Job {
            dir,
            header: Header { command: "train".into(), kind: self.kind.into(), csv_rows: 0 },
            unit: self.unit,
            total: self.total,
            every: self.every,
            stop_after,
            spec: self.spec(r),
            protocol: &protocol,
        };
        driver::run(&job, state, csv, saved)
    }
}

/// Start a training run of `r` (whose `run.seed` is set) in `out`, or in a new directory under
/// `runs/` named after `name`.
pub fn start(r: &Resolved, name: &str, out: Option<&Path>, stop_after: Option<u64>) -> Result<Outcome> {
    let seed = r.cfg.run.seed.context("the resolved config has no run.seed")?;
    let toml_text = toml::to_string(&r.cfg).map_err(|e| crate::fault!("serialize the resolved config: {e}"))?;
    let dir = dir::create(out, name, seed, &toml_text)?;
    let p = Parts::new(r)?;
    let mut env = p.env.clone();
    eprintln!("{}", crate::references::write(&dir, &mut env, &p.tasks, &r.cfg.eval, &r.planner)?);
    let state = p.fresh(r, seed)?;
    let csv = CsvLog::create(&dir.join(TRAIN_CSV), &p.unit.header())?;
    eprintln!("run directory: {} (seed {seed})", dir.display());
    let ending = p.go(r, &dir, state, csv, None, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), unit: p.unit, ending: Some(ending) })
}

/// Continue the training run in `dir` from its newest saved state; `every` overrides its
/// `checkpoint-every`.
pub fn resume(dir: &Path, every: Option<u64>, stop_after: Option<u64>) -> Result<Outcome> {
    let _lock = dir::claim(dir)?;
    let cfg_path = dir::run_config(dir)?;
    match RunKind::of(dir) {
        Some(RunKind::Training) => {}
        Some(RunKind::FineTuning { .. }) => {
            return Err(Error::Usage(format!(
                "--resume {}: a fine-tuning run: use chrono eval --resume",
                dir.display()
            )))
        }
        None => return Err(Error::Usage(format!("--resume {}: not a training run (no {TRAIN_CSV})", dir.display()))),
    }
    if dir::finished(dir) {
        return Ok(Outcome { dir: dir.to_path_buf(), unit: Unit::Episodes, ending: None });
    }
    let r = crate::config::load(&cfg_path, &[], &[])?;
    let mut p = Parts::new(&r)?;
    if let Some(n) = every {
        p.every = n;
    }
    state::clean_partial(dir);
    let (state, rows, saved) = match state::load_newest(dir, &p.spec(&r))? {
        Some((st, h, at)) => {
            eprintln!("resuming {} from {} ({} {} done)", dir.display(), at.display(), st.done, p.unit.name());
            let done = st.done;
            (st, h.csv_rows, Some((done, at)))
        }
        None => {
            // Killed before its first state: start again (the same seed gives the same run).
            eprintln!("{}: no saved state; starting the run again", dir.display());
            let seed = r.cfg.run.seed.context("config.toml has no run.seed")?;
            (p.fresh(&r, seed)?, 0, None)
        }
    };
    let csv = CsvLog::resume(&dir.join(TRAIN_CSV), &p.unit.header(), rows)?;
    let ending = p.go(&r, dir, state, csv, saved, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), unit: p.unit, ending: Some(ending) })
}
