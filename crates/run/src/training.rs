//! A `chrono train` run: single-task MADDPG (`run.kind = "maddpg"`), or pre-training on the
//! training tasks with domain randomization (`"dr"`) or Reptile-MADDPG (`"meta"`), or
//! MAPPO on one task or pre-trained by META / DR (`run.learner = "mappo"`,
//! [`crate::mappo_train`], [`crate::mappo_pretrain`]). Started fresh
//! ([`start`]) it claims a run directory, writes the resolved config, the references and a
//! first state; resumed ([`resume`]) it continues from the newest saved state, exactly.
//! Status lines go to stderr; the summary line is the caller's.
use std::path::{Path, PathBuf};

use chrono_env::{Env, Task};
use chrono_meta::{stream, EvalRow, Learner, Method, Stream, TrainState};

use crate::config::{Kind, LearnerKind, Resolved};
use crate::csv_log::CsvLog;
use crate::dir::{self, RunKind, TRAIN_CSV};
use crate::driver::{self, Ending, Job, Protocol, Unit, Units};
use crate::error::{Context, Error, Result};
use crate::mappo_pretrain::PretrainSpec;
use crate::mappo_pretrain_state::{MappoPretrainManifest, MappoPretrainState};
use crate::mappo_state::MappoState;
use crate::references::References;
use crate::state::{self, Header, Saved};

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
    /// The config the run started from, pinned in every state.
    pin: Vec<u8>,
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
        let mappo = &r.cfg.mappo_train;
        let (tasks, unit, total, every) = match r.cfg.run.kind {
            Kind::Maddpg if r.cfg.run.learner == LearnerKind::Mappo => {
                (vec![r.task], Unit::Iterations, mappo.iterations, mappo.checkpoint_every)
            }
            Kind::Maddpg => (vec![r.task], Unit::Episodes, r.cfg.train.episodes, r.cfg.train.checkpoint_every),
            Kind::Dr | Kind::Meta => (
                r.split.train.iter().map(|&t| Task::from_index(n, t)).collect::<Result<_, _>>()?,
                Unit::Epochs,
                r.cfg.pretrain.epochs,
                r.cfg.pretrain.checkpoint_every,
            ),
        };
        let kind = match (r.cfg.run.learner, r.cfg.run.kind) {
            (LearnerKind::Maddpg, k) => k.name(),
            (LearnerKind::Mappo, Kind::Maddpg) => MAPPO_KIND,
            (LearnerKind::Mappo, Kind::Meta) => MAPPO_META_KIND,
            (LearnerKind::Mappo, Kind::Dr) => MAPPO_DR_KIND,
        };
        Ok(Parts { pin: Vec::new(), n, env, tasks, unit, total, every, kind })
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

    fn spec<'a>(&'a self, r: &'a Resolved) -> state::Spec<'a, TrainState> {
        state::Spec::maddpg(&r.cfg.maddpg, &r.cfg.schedule, self.n, self.env.obs_dim(), "train", self.kind)
    }

    /// MADDPG's protocols (single task, DR, META) over chrono-meta.
    fn maddpg_protocol<'a>(&'a self, r: &'a Resolved) -> Box<Protocol<'a, TrainState>> {
        let method = Self::method(r);
        Box::new(move |st: &mut TrainState, rep: &mut dyn Units<TrainState>| -> Result<EvalRow> {
            let mut env = self.env.clone();
            let (tasks, eval) = (&self.tasks, &r.cfg.eval);
            Ok(match r.cfg.run.kind {
                Kind::Maddpg => chrono_meta::train_from(st, &mut env, tasks, tasks, &r.cfg.train, eval, rep)?,
                Kind::Dr | Kind::Meta => {
                    chrono_meta::pretrain_from(method, st, &env, tasks, &r.cfg.pretrain, eval, rep)?
                }
            })
        })
    }

    /// Drive the run from `state` (fresh, or loaded with `saved`).
    #[allow(clippy::too_many_arguments)]
    fn go<S: Saved>(
        &self,
        dir: &Path,
        spec: state::Spec<'_, S>,
        protocol: &Protocol<'_, S>,
        state: S,
        csv: CsvLog,
        saved: Option<(u64, PathBuf)>,
        stop_after: Option<u64>,
    ) -> Result<Ending> {
        let job = Job {
            dir,
            pin: &self.pin,
            header: Header { command: "train".into(), kind: self.kind.into(), csv_rows: 0 },
            unit: self.unit,
            total: self.total,
            every: self.every,
            stop_after,
            spec,
            protocol,
        };
        driver::run(&job, state, csv, saved)
    }

    /// Continue the run in `dir` with `csv` from its newest state, or from the start when
    /// `fresh` (a new run) or when it has none.
    #[allow(clippy::too_many_arguments)]
    fn drive<'s, S: Saved>(
        &'s self,
        r: &'s Resolved,
        dir: &Path,
        spec: impl Fn() -> state::Spec<'s, S>,
        protocol: &Protocol<'_, S>,
        fresh: impl Fn(u64) -> Result<S>,
        resuming: bool,
        stop_after: Option<u64>,
    ) -> Result<Ending> {
        let seed = r.cfg.run.seed.context("the resolved config has no run.seed")?;
        let found = if resuming { state::load_newest(dir, &spec())? } else { None };
        let (state, rows, saved) = match found {
            Some((st, h, at)) => {
                eprintln!("resuming {} from {} ({} {} done)", dir.display(), at.display(), st.done(), self.unit.name());
                let done = st.done();
                (st, h.csv_rows, Some((done, at)))
            }
            None => {
                if resuming {
                    // Killed before its first state: start again (the same seed gives the same run).
                    eprintln!("{}: no saved state; starting the run again", dir.display());
                }
                (fresh(seed)?, 0, None)
            }
        };
        let csv = if resuming {
            CsvLog::resume(&dir.join(TRAIN_CSV), &self.unit.header(), rows)?
        } else {
            CsvLog::create(&dir.join(TRAIN_CSV), &self.unit.header())?
        };
        if !resuming {
            eprintln!("run directory: {} (seed {seed})", dir.display());
        }
        self.go(dir, spec(), protocol, state, csv, saved, stop_after)
    }

    /// Start (`resuming` false) or continue the run in `dir`, with its learner.
    fn run(&self, r: &Resolved, dir: &Path, resuming: bool, stop_after: Option<u64>) -> Result<Ending> {
        match r.cfg.run.learner {
            LearnerKind::Maddpg => {
                let protocol = self.maddpg_protocol(r);
                let fresh = |seed| self.fresh(r, seed);
                self.drive(r, dir, || self.spec(r), &*protocol, fresh, resuming, stop_after)
            }
            LearnerKind::Mappo if r.cfg.run.kind != Kind::Maddpg => {
                let (method, kind) = (Self::method(r), self.kind);
                let spec = PretrainSpec {
                    method,
                    env: &r.env,
                    tasks: &self.tasks,
                    pretrain: &r.cfg.pretrain,
                    inner: &r.cfg.mappo_pretrain,
                    eval: &r.cfg.eval,
                };
                let protocol = |st: &mut MappoPretrainState, rep: &mut dyn Units<MappoPretrainState>| {
                    crate::mappo_pretrain::pretrain_from(st, &spec, rep)
                };
                let fresh = |seed| {
                    let theta = r.cfg.mappo.init(self.n, self.env.obs_dim(), &mut stream(seed, Stream::Init, 0))?;
                    MappoPretrainState::new(method, theta, &r.env, &self.tasks, seed)
                };
                let restore = move |m: &MappoPretrainManifest, data: &std::collections::BTreeMap<String, Vec<u8>>| {
                    MappoPretrainState::restore(m, data, method, &r.cfg.mappo, &r.env, &self.tasks)
                };
                let spec = || state::Spec { command: "train", kind, restore: Box::new(restore) };
                self.drive(r, dir, spec, &protocol, fresh, resuming, stop_after)
            }
            LearnerKind::Mappo => {
                let protocol = |st: &mut MappoState, rep: &mut dyn Units<MappoState>| {
                    let budget = &r.cfg.mappo_train;
                    crate::mappo_train::train_from(st, &r.env, r.task, budget, &r.cfg.eval, rep)
                };
                let fresh = |seed| {
                    let learner = r.cfg.mappo.init(self.n, self.env.obs_dim(), &mut stream(seed, Stream::Init, 0))?;
                    MappoState::new(learner, &r.env, r.task, seed)
                };
                let spec = || mappo_spec(r, "train", MAPPO_KIND);
                self.drive(r, dir, spec, &protocol, fresh, resuming, stop_after)
            }
        }
    }
}

/// The `kind` of a MAPPO training run's states.
const MAPPO_KIND: &str = "mappo";
/// The `kind` of a MAPPO META pre-training run's states.
const MAPPO_META_KIND: &str = "mappo-meta";
/// The `kind` of a MAPPO DR pre-training run's states.
const MAPPO_DR_KIND: &str = "mappo-dr";

/// What a MAPPO run's states are loaded with: `MappoState::restore` with the run's `[mappo]`,
/// world and task.
pub(crate) fn mappo_spec<'a>(r: &'a Resolved, command: &'a str, kind: &'a str) -> state::Spec<'a, MappoState> {
    let restore = move |m: &crate::mappo_state::MappoManifest, data: &std::collections::BTreeMap<String, Vec<u8>>| {
        MappoState::restore(m, data, &r.cfg.mappo, &r.env, r.task)
    };
    state::Spec { command, kind, restore: Box::new(restore) }
}

/// Start a training run of `r` (whose `run.seed` is set) in `out`, or in a new directory under
/// `runs/` named after `name`.
pub fn start(r: &Resolved, name: &str, out: Option<&Path>, stop_after: Option<u64>) -> Result<Outcome> {
    let seed = r.cfg.run.seed.context("the resolved config has no run.seed")?;
    let toml_text = r.cfg.to_run_toml().map_err(|e| crate::fault!("serialize the resolved config: {e}"))?;
    let dir = dir::create(out, name, seed, &toml_text)?;
    let mut p = Parts::new(r)?;
    p.pin = dir.pin().to_vec();
    let mut env = p.env.clone();
    match crate::references::write(&dir, &mut env, &p.tasks, &r.cfg.eval, &r.planner)? {
        References::Written(line) => eprintln!("{line}"),
        References::Stopped(signal) => {
            let path = dir.to_path_buf();
            let removed = dir.discard();
            return Ok(Outcome { dir: path, unit: p.unit, ending: Some(Ending::NotStarted { signal, removed }) });
        }
    }
    let ending = p.run(r, &dir, false, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), unit: p.unit, ending: Some(ending) })
}

/// Continue the training run in `dir` from its newest saved state; `every` overrides its
/// `checkpoint-every`.
pub fn resume(dir: &Path, every: Option<u64>, stop_after: Option<u64>) -> Result<Outcome> {
    let _lock = dir::claim(dir)?;
    let pin = state::pinned_config(dir)?;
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
    let r = resolve_pin(dir, &pin)?;
    r.cfg.run.seed.context("config.toml has no run.seed")?;
    let mut p = Parts::new(&r)?;
    p.pin = pin.clone();
    if let Some(n) = every {
        p.every = n;
    }
    state::clean_partial(dir);
    let ending = p.run(&r, dir, true, stop_after)?;
    Ok(Outcome { dir: dir.to_path_buf(), unit: p.unit, ending: Some(ending) })
}

/// The resolved config of the run in `dir` from its pin (the bytes of its `config.toml`, read
/// once by [`dir::claim`]): parsed from those bytes, never from the file again.
pub(crate) fn resolve_pin(dir: &Path, pin: &[u8]) -> Result<Resolved> {
    let name = dir.join(dir::CONFIG).display().to_string();
    let text = std::str::from_utf8(pin).map_err(|_| Error::Usage(format!("{name}: not UTF-8")))?;
    Ok(crate::config::parse(&name, text, &[], &[])?)
}
