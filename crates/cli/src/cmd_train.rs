//! `chrono train --config FILE`: train MADDPG on one task (`run.kind = "maddpg"`), or pre-train
//! on the training tasks with domain randomization (`"dr"`) or Reptile-MADDPG (`"meta"`), writing
//! a run directory with the resolved config, `train.csv`, `references.csv` and a checkpoint.
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use chrono_env::{Flow, Task};
use chrono_meta::{stream, EvalRow, Learner, Method, Reporter, Stream};

use crate::config::{self, Kind};
use crate::progress;
use crate::rundir::{self, CsvLog};

/// Arguments of `chrono train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The TOML config (see configs/).
    #[arg(long)]
    config: PathBuf,
    /// Run seed (overrides run.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Training episodes (overrides train.episodes).
    #[arg(long)]
    episodes: Option<u64>,
    /// Pre-training epochs (overrides pretrain.epochs).
    #[arg(long)]
    epochs: Option<u64>,
    /// Run directory (default: runs/<config>__s<seed>__<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override any config value: --set env.beta=1.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// File name of a run's final checkpoint.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

/// Header of `train.csv`.
pub const TRAIN_CSV_HEADER: &str = "episode,env_steps,updates,wall_s,mean_return,ci95,std,n";

/// The fields of one evaluation row (floats in their shortest exact form).
pub fn row_fields(r: &EvalRow) -> Vec<String> {
    vec![
        r.episodes.to_string(),
        r.env_steps.to_string(),
        r.updates.to_string(),
        format!("{:.3}", r.wall_s),
        format!("{:?}", r.eval.mean),
        format!("{:?}", r.eval.ci95),
        format!("{:?}", r.eval.std),
        r.eval.n.to_string(),
    ]
}

/// Writes rows to a CSV and drives the progress bar.
pub struct CsvReporter {
    /// The CSV.
    pub csv: CsvLog,
    /// The bar.
    pub bar: indicatif::ProgressBar,
    /// Time of the start, for steps/s.
    pub start: Instant,
    /// Last evaluation mean.
    pub last: f64,
}

impl Reporter for CsvReporter {
    fn row(&mut self, r: &EvalRow) -> chrono_meta::Result<Flow> {
        self.csv.row(&row_fields(r)).map_err(|e| chrono_meta::Error::Report(format!("{e:#}")))?;
        self.last = r.eval.mean;
        Ok(Flow::Continue)
    }
    fn progress(&mut self, episodes: u64, env_steps: u64) -> Flow {
        self.bar.set_position(episodes);
        if episodes % 10 == 0 {
            let sps = env_steps as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            self.bar.set_message(format!("{sps:.0} env steps/s | eval {:.2}", self.last));
        }
        Flow::Continue
    }
}

/// Evaluate the reference policies (stand still, random, scripted) on the run's evaluation
/// episodes and write `references.csv`, so every curve has its yardsticks beside it.
pub fn write_references(
    dir: &std::path::Path,
    env: &mut chrono_env::Env,
    tasks: &[Task],
    eval: &chrono_meta::EvalConfig,
    beta: f64,
) -> Result<()> {
    let mut text = String::from("policy,mean_return,ci95,std,n\n");
    let mut line = Vec::new();
    for name in ["zero", "random", "scripted"] {
        let mut summaries = Vec::new();
        // The scripted controller knows the order: evaluate it task by task, then pool.
        let mut returns_mean = 0.0;
        for t in tasks {
            let mut p = crate::cmd_rollout::named_policy(name, *t, beta)?;
            let s = chrono_meta::evaluate(env, std::slice::from_ref(t), &mut p, eval)?;
            returns_mean += s.mean / tasks.len() as f64;
            summaries.push(s);
        }
        let s = pool(&summaries);
        debug_assert!((s.mean - returns_mean).abs() < 1e-9);
        text.push_str(&format!("{name},{:?},{:?},{:?},{}\n", s.mean, s.ci95, s.std, s.n));
        line.push(format!("{name} {:.2}", s.mean));
    }
    crate::atomic::write(&dir.join("references.csv"), text.as_bytes(), "run directory")?;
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
    let mut sets = a.sets.clone();
    if let Some(s) = a.seed {
        sets.push(format!("run.seed={s}"));
    }
    if let Some(e) = a.episodes {
        sets.push(format!("train.episodes={e}"));
    }
    if let Some(e) = a.epochs {
        sets.push(format!("pretrain.epochs={e}"));
    }
    let mut r = config::load(&a.config, &sets)?;
    let seed = *r.cfg.run.seed.get_or_insert_with(rundir::fresh_seed);
    let name = r.cfg.run.name.clone().unwrap_or_else(|| {
        a.config.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into())
    });
    let toml_text = toml::to_string(&r.cfg).context("serialize the resolved config")?;
    let dir = rundir::create(a.out.as_deref(), &name, seed, &toml_text)?;

    let n = r.cfg.env.agents;
    let mut env = r.env.init(r.task)?;
    let maddpg = r.cfg.maddpg.init(n, env.obs_dim(), &mut stream(seed, Stream::Init, 0))?;
    let learner = Learner::new(maddpg, r.cfg.schedule.clone())?;
    let train_tasks: Vec<Task> = match r.cfg.run.kind {
        Kind::Maddpg => vec![r.task],
        Kind::Dr | Kind::Meta => r.split.train.iter().map(|&t| Task::from_index(n, t)).collect::<Result<_, _>>()?,
    };
    write_references(&dir, &mut env, &train_tasks, &r.cfg.eval, r.cfg.env.beta)?;
    let start = Instant::now();
    let (header, total, unit) = match r.cfg.run.kind {
        Kind::Maddpg => (TRAIN_CSV_HEADER.to_string(), r.cfg.train.episodes, "episodes"),
        Kind::Dr | Kind::Meta => (TRAIN_CSV_HEADER.replacen("episode", "epoch", 1), r.cfg.pretrain.epochs, "epochs"),
    };
    let mut rep = CsvReporter {
        csv: CsvLog::create(&dir.join("train.csv"), &header)?,
        bar: progress::bar(total, unit),
        start,
        last: f64::NAN,
    };
    eprintln!("run directory: {}", dir.display());
    let result = match r.cfg.run.kind {
        Kind::Maddpg => {
            let mut learner = learner;
            chrono_meta::train(
                &mut learner,
                &mut env,
                &train_tasks,
                &train_tasks,
                &r.cfg.train,
                &r.cfg.eval,
                seed,
                &mut rep,
            )
            .map(|last| (learner.maddpg, last))
        }
        Kind::Dr | Kind::Meta => {
            let method = if r.cfg.run.kind == Kind::Meta { Method::Meta } else { Method::Dr };
            chrono_meta::pretrain(method, learner, &env, &train_tasks, &r.cfg.pretrain, &r.cfg.eval, seed, &mut rep)
                .map(|p| (p.maddpg, p.last))
        }
    };
    rep.bar.finish_and_clear();
    rep.csv.sync()?;
    let (maddpg, last) = result?;
    maddpg.save(dir.join(CHECKPOINT))?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{} {unit}, {} env steps, {} updates in {:.1} s: {:.0} env steps/s, {:.0} updates/s; eval return {:.2} +- {:.2}; run in {}",
        last.episodes,
        last.env_steps,
        last.updates,
        secs,
        last.env_steps as f64 / secs,
        last.updates as f64 / secs,
        last.eval.mean,
        last.eval.ci95,
        dir.display()
    );
    Ok(())
}
