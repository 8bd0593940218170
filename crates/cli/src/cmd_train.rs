//! `chrono train --config FILE`: train MADDPG on one task (`run.kind = "maddpg"`), or pre-train
//! on the training tasks with domain randomization (`"dr"`) or Reptile-MADDPG (`"meta"`), writing
//! a run directory with the resolved config, `train.csv`, `references.csv`, saved training
//! states (`state/`, every `--checkpoint-every` units) and a checkpoint.
//! `chrono train --resume RUN_DIR` continues a run from its newest state, exactly.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use chrono_env::Task;
use chrono_meta::{stream, EvalRow, Learner, Method, Reporter, Stream, TrainState};

use crate::config::{self, Kind};
use crate::progress;
use crate::rundir::{self, CsvLog};
use crate::state;
use crate::training::{drive, exit_stopped, Ending, RunReporter};
use crate::usage::Usage;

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
    /// Save the whole training state every N episodes (maddpg) or epochs (dr, meta), keeping
    /// the last 3; 0 = only before the first and when stopped (overrides
    /// train.checkpoint-every / pretrain.checkpoint-every). A finished run keeps none.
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

/// File name of a run's final checkpoint.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

/// Header of `train.csv`.
pub const TRAIN_CSV_HEADER: &str = "episode,env_steps,updates,wall_s,mean_return,ci95,std,n";

/// Evaluate the reference policies (stand still, random, scripted, and the order-aware planner
/// with `planner`'s budget, the ceiling) on the run's evaluation episodes and write
/// `references.csv`, so every curve has its yardsticks beside it.
pub fn write_references(
    dir: &std::path::Path,
    env: &mut chrono_env::Env,
    tasks: &[Task],
    eval: &chrono_meta::EvalConfig,
    planner: &chrono_env::PlannerConfig,
) -> Result<()> {
    let keep = *env.task();
    let mut text = String::from("policy,mean_return,ci95,std,n\n");
    let mut line = Vec::new();
    // With an inferred context, also the scripted controller that reads the inferred order:
    // what inferring the order costs a controller that otherwise knows what to do.
    let inferred = env.config().scenario.context == chrono_env::OrderContext::Inferred;
    let names: &[&str] = if inferred {
        &["zero", "random", "scripted", "scripted-inferred", "planner"]
    } else {
        &["zero", "random", "scripted", "planner"]
    };
    let choice = crate::cmd_rollout::PlannerChoice { config: *planner, order: None };
    for &name in names {
        let mut summaries = Vec::new();
        // The scripted controller knows the order: evaluate it task by task, then pool.
        let mut returns_mean = 0.0;
        for t in tasks {
            env.set_task(*t)?;
            let mut p = crate::cmd_rollout::named_policy(name, env, &choice)?;
            let s = chrono_meta::evaluate(env, std::slice::from_ref(t), &mut p, eval)?;
            returns_mean += s.mean / tasks.len() as f64;
            summaries.push(s);
        }
        let s = pool(&summaries);
        debug_assert!((s.mean - returns_mean).abs() < 1e-9);
        text.push_str(&format!("{name},{:?},{:?},{:?},{}\n", s.mean, s.ci95, s.std, s.n));
        line.push(format!("{name} {:.2}", s.mean));
    }
    env.set_task(keep)?;
    crate::atomic::write(&dir.join(crate::rundir::REFERENCES), text.as_bytes(), "run directory")?;
    eprintln!("references on the evaluation episodes: {}", line.join(", "));
    Ok(())
}

/// Pool equally sized per-task summaries into one (as if all episodes were one sample).
fn pool(parts: &[chrono_meta::Summary]) -> chrono_meta::Summary {
    let n: usize = parts.iter().map(|p| p.n).sum();
    let mean = parts.iter().map(|p| p.mean * p.n as f64).sum::<f64>() / n as f64;
    let ss: f64 =
        parts.iter().map(|p| (p.n as f64 - 1.0) * p.std * p.std + p.n as f64 * (p.mean - mean) * (p.mean - mean)).sum();
    let std = if n > 1 { (ss / (n as f64 - 1.0)).sqrt() } else { 0.0 };
    let ci95 = if n > 1 { chrono_meta::stats::t975(n - 1) * std / (n as f64).sqrt() } else { 0.0 };
    chrono_meta::Summary { n, mean, std, ci95 }
}

/// Run `chrono train`.
pub fn run(a: Args) -> Result<()> {
    crate::signals::install();
    if let Some(dir) = a.resume.clone() {
        return resume(&dir, &a);
    }
    let config = a.config.clone().context("--config or --resume is required")?;
    // Flags are overrides too, named as the user typed them in an error.
    let mut flags: Vec<(String, String)> = Vec::new();
    if let Some(s) = a.seed {
        flags.push((format!("--seed {s}"), format!("run.seed={s}")));
    }
    if let Some(e) = a.episodes {
        flags.push((format!("--episodes {e}"), format!("train.episodes={e}")));
    }
    if let Some(e) = a.epochs {
        flags.push((format!("--epochs {e}"), format!("pretrain.epochs={e}")));
    }
    if let Some(n) = a.checkpoint_every {
        flags.push((format!("--checkpoint-every {n}"), format!("train.checkpoint-every={n}")));
        flags.push((format!("--checkpoint-every {n}"), format!("pretrain.checkpoint-every={n}")));
    }
    let mut r = config::load_with_flags(&config, &a.sets, &flags)?;
    let seed = *r.cfg.run.seed.get_or_insert_with(rundir::fresh_seed);
    let name = r.cfg.run.name.clone().unwrap_or_else(|| {
        config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into())
    });
    let toml_text = toml::to_string(&r.cfg).context("serialize the resolved config")?;
    let dir = rundir::create(a.out.as_deref(), &name, seed, &toml_text)?;
    let p = Parts::new(&r)?;
    let mut env = p.env.clone();
    write_references(&dir, &mut env, &p.train_tasks, &r.cfg.eval, &r.planner)?;
    let state = p.fresh(&r, seed)?;
    let csv = CsvLog::create(&dir.join("train.csv"), &p.header)?;
    eprintln!("run directory: {} (seed {seed})", dir.display());
    go(&a, &r, &p, &dir, state, csv, None)
}

/// What a run builds from its config (fresh or resumed alike).
struct Parts {
    n: usize,
    env: chrono_env::Env,
    train_tasks: Vec<Task>,
    header: String,
    total: u64,
    unit: &'static str,
    kind: &'static str,
    every: u64,
}

impl Parts {
    fn new(r: &config::Resolved) -> Result<Self> {
        let n = r.cfg.env.agents;
        let env = r.env.init(r.task)?;
        let train_tasks: Vec<Task> = match r.cfg.run.kind {
            Kind::Maddpg => vec![r.task],
            Kind::Dr | Kind::Meta => r.split.train.iter().map(|&t| Task::from_index(n, t)).collect::<Result<_, _>>()?,
        };
        let (header, total, unit, every) = match r.cfg.run.kind {
            Kind::Maddpg => {
                (TRAIN_CSV_HEADER.to_string(), r.cfg.train.episodes, "episodes", r.cfg.train.checkpoint_every)
            }
            Kind::Dr | Kind::Meta => (
                TRAIN_CSV_HEADER.replacen("episode", "epoch", 1),
                r.cfg.pretrain.epochs,
                "epochs",
                r.cfg.pretrain.checkpoint_every,
            ),
        };
        let kind = match r.cfg.run.kind {
            Kind::Maddpg => "maddpg",
            Kind::Dr => "dr",
            Kind::Meta => "meta",
        };
        Ok(Parts { n, env, train_tasks, header, total, unit, kind, every })
    }

    fn method(&self, r: &config::Resolved) -> Method {
        if r.cfg.run.kind == Kind::Meta {
            Method::Meta
        } else {
            Method::Dr
        }
    }

    /// The state before the first unit: fresh weights from the init stream, empty replay.
    fn fresh(&self, r: &config::Resolved, seed: u64) -> Result<TrainState> {
        let maddpg = r.cfg.maddpg.init(self.n, self.env.obs_dim(), &mut stream(seed, Stream::Init, 0))?;
        let learner = Learner::new(maddpg, r.cfg.schedule.clone())?;
        Ok(match r.cfg.run.kind {
            Kind::Maddpg => TrainState::train(learner, seed),
            Kind::Dr | Kind::Meta => TrainState::pretrain(self.method(r), learner, self.train_tasks.len(), seed),
        })
    }

    fn spec<'a>(&'a self, r: &'a config::Resolved) -> state::Spec<'a> {
        state::Spec {
            maddpg: &r.cfg.maddpg,
            schedule: &r.cfg.schedule,
            n_agents: self.n,
            obs_dim: self.env.obs_dim(),
            command: "train",
            kind: self.kind,
        }
    }
}

/// `chrono train --resume DIR`.
fn resume(dir: &Path, a: &Args) -> Result<()> {
    let _lock = rundir::claim(dir)?;
    let cfg_path = rundir::run_config(dir)?;
    if !dir.join("train.csv").is_file() {
        let fine_tuning = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with("eval-task"));
        let hint = if fine_tuning {
            "a fine-tuning run: use chrono eval --resume"
        } else {
            "not a training run (no train.csv)"
        };
        return Err(Usage(format!("--resume {}: {hint}", dir.display())).into());
    }
    if rundir::finished(dir) {
        return Ok(());
    }
    let r = config::load(&cfg_path, &[])?;
    let mut p = Parts::new(&r)?;
    if let Some(n) = a.checkpoint_every {
        p.every = n;
    }
    state::clean_partial(dir);
    let (state, rows, saved) = match state::load_newest(dir, &p.spec(&r))? {
        Some((st, h, at)) => {
            eprintln!("resuming {} from {} ({} {} done)", dir.display(), at.display(), st.done, p.unit);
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
    let csv = CsvLog::resume(&dir.join("train.csv"), &p.header, rows)?;
    go(a, &r, &p, dir, state, csv, saved)
}

/// Train from `state` to the end (or a stop), then write the checkpoint and the summary line.
fn go(
    a: &Args,
    r: &config::Resolved,
    p: &Parts,
    dir: &Path,
    mut state: TrainState,
    csv: CsvLog,
    saved: Option<(u64, PathBuf)>,
) -> Result<()> {
    let start = Instant::now();
    let mut rep = RunReporter {
        csv,
        bar: progress::bar(p.total, p.unit),
        start,
        last: f64::NAN,
        dir: dir.to_path_buf(),
        header: state::Header { command: "train".into(), kind: p.kind.into(), csv_rows: 0 },
        every: p.every,
        total: p.total,
        stop_after: a.stop_after,
        saved,
        done: 0,
        stopped: None,
        bad_row: false,
    };
    rep.bar.set_position(state.done);
    let spec = p.spec(r);
    let load = |d: &Path| state::load(d, &spec).map(|(s, _)| s);
    let method = p.method(r);
    let run = |st: &mut TrainState, rep: &mut dyn Reporter| -> chrono_meta::Result<EvalRow> {
        let mut env = p.env.clone();
        let (tasks, eval) = (&p.train_tasks, &r.cfg.eval);
        match r.cfg.run.kind {
            Kind::Maddpg => chrono_meta::train_from(st, &mut env, tasks, tasks, &r.cfg.train, eval, rep),
            Kind::Dr | Kind::Meta => chrono_meta::pretrain_from(method, st, &env, tasks, &r.cfg.pretrain, eval, rep),
        }
    };
    let steps0 = state.env_steps();
    let last = match drive(&mut rep, &mut state, &load, &run)? {
        Ending::Finished(last) => last,
        Ending::Stopped(sig) => {
            exit_stopped(sig, "train", dir, state.done, p.unit, rep.saved.as_ref().map(|(_, d)| d.as_path()))
        }
    };
    state.trained().save(dir.join(CHECKPOINT))?;
    state::remove_all(dir)?;
    let secs = start.elapsed().as_secs_f64();
    let steps = state.env_steps() - steps0;
    println!(
        "{} {}, {} env steps, {} updates in {:.1} s: {:.0} env steps/s, {:.0} updates/s; eval return {:.2} +- {:.2} {}; run in {}",
        last.episodes,
        p.unit,
        last.env_steps,
        last.updates,
        secs,
        steps as f64 / secs,
        last.updates as f64 / secs,
        last.eval.mean,
        last.eval.ci95,
        crate::training::yardsticks(dir, &dir.join("train.csv"), false),
        dir.display()
    );
    Ok(())
}
