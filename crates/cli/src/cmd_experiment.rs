//! `chrono experiment --config configs/paper.toml`: a protocol of pre-training and fine-tuning runs (the paper's, or a variant). Runs the
//! independent runs in parallel (one thread each), skips runs that already finished, and writes
//! the report (`tables.md`, figures) when the plan is complete. `--plan` lists the runs;
//! `--shard i/n` runs one shard of them (Slurm / Kubernetes indices are read from the environment),
//! and `chrono report DIR` merges the shards' results.
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};

use crate::children::Children;
use crate::experiment::{self, Run};
use crate::progress;
use crate::runlock::RunLock;
use crate::signals;
use crate::usage::Usage;

/// Arguments of `chrono experiment`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The experiment file (e.g. configs/paper.toml).
    #[arg(long)]
    config: PathBuf,
    /// Seeds per method (overrides experiment.seeds).
    #[arg(long)]
    seeds: Option<u64>,
    /// Fine-tune on these tasks (comma-separated; overrides experiment.test-tasks), e.g. a
    /// validation order from the training split while choosing a variant.
    #[arg(long, value_delimiter = ',', value_name = "T,T")]
    test_tasks: Option<Vec<usize>>,
    /// Add an override to every run, pre-training and fine-tuning alike (appended to
    /// experiment.set; repeatable), e.g. --set env.beta=3.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Add an override to every fine-tuning run (appended to experiment.finetune-set;
    /// repeatable), e.g. --finetune-set finetune.actor-lr=1e-4.
    #[arg(long = "finetune-set", value_name = "KEY=VALUE")]
    finetune_sets: Vec<String>,
    /// Runs at once (default: SLURM_CPUS_PER_TASK under Slurm, else the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Experiment directory (default: runs/<experiment.name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the plan (one run per line) and exit.
    #[arg(long)]
    plan: bool,
    /// Fine-tune from the pre-trained checkpoints of another experiment directory (its
    /// pretrain/) instead of pre-training: fine-tuning variants over one set of pre-trained
    /// policies. OUT/pretrain becomes a link to it, for the report.
    #[arg(long, value_name = "DIR")]
    pretrained: Option<PathBuf>,
    /// Run only shard i of n (e.g. 0/4); default: the Slurm array task's position among the
    /// array's task ids (SLURM_ARRAY_TASK_ID, _MIN, _MAX, _STEP), or JOB_COMPLETION_INDEX of
    /// CHRONO_SHARDS (Kubernetes).
    #[arg(long)]
    shard: Option<String>,
    /// The Slurm array's spec, as given to `sbatch --array`, when it is a list of task ids
    /// (e.g. 0,3) that SLURM_ARRAY_TASK_MIN/MAX/STEP cannot describe.
    #[arg(long, value_name = "SPEC")]
    array: Option<String>,
}

/// Run `chrono experiment`.
pub fn run(a: Args) -> Result<()> {
    signals::install();
    let mut cfg = experiment::load(&a.config)?;
    if let Some(s) = a.seeds {
        if s == 0 {
            return Err(Usage("--seeds 0: must be at least 1".into()).into());
        }
        cfg.seeds = s;
    }
    cfg.set.extend(a.sets.iter().cloned());
    cfg.finetune_set.extend(a.finetune_sets.iter().cloned());
    if let Some(t) = &a.test_tasks {
        cfg.test_tasks = t.clone();
    }
    let out = a.out.clone().unwrap_or_else(|| Path::new(crate::rundir::RUNS).join(&cfg.name));
    // Everything that can refuse the command comes before anything is written: the configs the
    // runs will read (an existing experiment's own copies, else the originals) are validated.
    snapshot_configs(&mut cfg, &out, false)?;
    experiment::validate(&cfg, &a.config.display().to_string())?;
    if let Some(dir) = &a.pretrained {
        check_pretrained(&cfg, dir)?;
    }
    let env = experiment::ProcessEnv;
    let shard = experiment::shard(a.shard.as_deref(), a.array.as_deref(), &env)?;
    let jobs = experiment::jobs(a.jobs, &env)?;
    if std::fs::metadata(&out).is_ok_and(|m| !m.is_dir()) {
        return Err(Usage(format!("--out {}: is a file, not a directory", out.display())).into());
    }
    if let Some(dir) = &a.pretrained {
        link_pretrained(dir, &out, false)?;
    }
    snapshot_configs(&mut cfg, &out, !a.plan)?;
    let plan = experiment::plan(&cfg, &out, a.pretrained.as_deref());
    let mine = experiment::shard_indices(&plan, shard);
    if a.plan {
        for &k in &mine {
            let r = &plan[k];
            let state = if experiment::is_done(&out, r) { "done" } else { "todo" };
            println!("{k}\t{state}\t{}\tchrono {}", r.id, r.args.join(" "));
        }
        return Ok(());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("--out {}: cannot create", out.display()))?;
    if let Some(dir) = &a.pretrained {
        link_pretrained(dir, &out, true)?;
    }
    // The experiment file next to its results, so `chrono report` knows the table columns.
    let pretrained = a.pretrained.as_ref().map(|d| d.display().to_string());
    let text = toml::to_string(&ExperimentOut { experiment: cfg.clone(), pretrained })?;
    crate::atomic::write(&out.join("experiment.toml"), text.as_bytes(), "experiment directory")?;

    let todo: Vec<usize> = mine.iter().copied().filter(|&k| !experiment::is_done(&out, &plan[k])).collect();
    let shard_txt = shard.map(|(i, n)| format!(" (shard {i}/{n})")).unwrap_or_default();
    eprintln!(
        "experiment {}{shard_txt}: {} runs, {} already finished, {} to do, in {}",
        cfg.name,
        mine.len(),
        mine.len() - todo.len(),
        todo.len(),
        out.display()
    );
    let failures = run_all(&plan, &todo, &out, jobs)?;
    if !failures.is_empty() {
        let list: Vec<String> = failures.iter().map(|(id, log)| format!("{id}, log: {}", log.display())).collect();
        anyhow::bail!("{} run(s) failed: {}", failures.len(), list.join(", "));
    }
    if plan.iter().all(|r| experiment::is_done(&out, r)) {
        let written = crate::cmd_report::report(&out, false)?;
        eprintln!("report: {}", written.join(", "));
    } else {
        eprintln!("this shard is done; when all shards are, run: chrono report {}", out.display());
    }
    Ok(())
}

/// Copy the META and DR configs into `OUT/configs/` the first time, and run from the copies, so
/// that editing `configs/*.toml` while an experiment runs (or before it is resumed) cannot change
/// its later runs. A copy that differs from the current file is kept, with a warning. With
/// `create = false` (`--plan`) nothing is written; existing copies are still used.
fn snapshot_configs(cfg: &mut experiment::ExperimentConfig, out: &Path, create: bool) -> Result<()> {
    let dir = out.join("configs");
    if create {
        std::fs::create_dir_all(&dir).with_context(|| format!("--out {}: cannot create", dir.display()))?;
    }
    for (name, path) in [("meta.toml", &mut cfg.meta), ("dr.toml", &mut cfg.dr)] {
        let copy = dir.join(name);
        if !create && !copy.is_file() {
            continue;
        }
        let current = std::fs::read(&*path).with_context(|| format!("{}: read", path.display()))?;
        match std::fs::read(&copy) {
            Ok(kept) if kept != current => eprintln!(
                "note: {} differs from {}; this experiment keeps using its copy",
                path.display(),
                copy.display()
            ),
            Ok(_) => {}
            Err(_) if create => crate::atomic::write(&copy, &current, "experiment directory")?,
            Err(_) => {}
        }
        *path = copy;
    }
    Ok(())
}

#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct ExperimentOut {
    pub(crate) experiment: experiment::ExperimentConfig,
    /// `--pretrained DIR`, when the pre-training came from another experiment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) pretrained: Option<String>,
}

/// Every META and DR pre-training the plan's seeds need is finished in `dir`.
fn check_pretrained(cfg: &experiment::ExperimentConfig, dir: &Path) -> Result<()> {
    for seed in cfg.base_seed..cfg.base_seed + cfg.seeds {
        for m in ["meta", "dr"] {
            let ck = dir.join("pretrain").join(m).join(format!("s{seed}")).join(crate::cmd_train::CHECKPOINT);
            if !ck.is_file() {
                return Err(Usage(format!(
                    "--pretrained {}: {} is missing (that experiment has not finished pre-training seed {seed})",
                    dir.display(),
                    ck.display()
                ))
                .into());
            }
        }
    }
    Ok(())
}

/// `OUT/pretrain` -> `DIR/pretrain` (absolute), so the report finds the pre-training curves.
/// With `create = false`, only check that it can be made (or is there already).
fn link_pretrained(dir: &Path, out: &Path, create: bool) -> Result<()> {
    let target =
        std::fs::canonicalize(dir.join("pretrain")).with_context(|| format!("--pretrained {}", dir.display()))?;
    let link = out.join("pretrain");
    match std::fs::read_link(&link) {
        Ok(t) if t == target => Ok(()),
        Ok(t) => Err(Usage(format!("{}: links to {}, not {}", link.display(), t.display(), target.display())).into()),
        Err(_) if link.exists() => Err(Usage(format!(
            "--pretrained {}: {} already holds this experiment's own pre-training",
            dir.display(),
            link.display()
        ))
        .into()),
        Err(_) if !create => Ok(()),
        Err(_) => {
            #[cfg(unix)]
            std::os::unix::fs::symlink(&target, &link).with_context(|| format!("link {}", link.display()))?;
            Ok(())
        }
    }
}

/// How one run of the plan ended.
enum Outcome {
    /// Its checkpoint is written.
    Done,
    /// Stopped by the forwarded signal, its state saved: a re-run resumes it.
    Stopped,
    /// Failed; the message says why, the log has the run's own output.
    Failed(String, PathBuf),
}

/// Run the `todo` plan indices on `jobs` workers, each run a `chrono` subprocess whose output goes
/// to `OUT/logs/<id>.log`. A run starts when its dependencies are done. A SIGINT or SIGTERM to
/// the experiment is forwarded to the running runs ([`Children`]); no new run starts, and once
/// every running one has saved and exited, so does the experiment, with 130 or 143. Returns the
/// failed runs.
fn run_all(plan: &[Run], todo: &[usize], out: &Path, jobs: usize) -> Result<Vec<(String, PathBuf)>> {
    if todo.is_empty() {
        return Ok(vec![]);
    }
    let exe = std::env::current_exe().context("locate the chrono binary")?;
    let bar = progress::bar(todo.len() as u64, "runs");
    struct State {
        queue: VecDeque<usize>,
        running: usize,
        failed: Vec<(String, PathBuf)>,
        stopped: usize,
        blocked: bool,
    }
    let state = Arc::new((
        Mutex::new(State {
            queue: todo.iter().copied().collect(),
            running: 0,
            failed: vec![],
            stopped: 0,
            blocked: false,
        }),
        std::sync::Condvar::new(),
    ));
    let children = Children::default();
    std::thread::scope(|scope| {
        let mut workers = Vec::new();
        for _ in 0..jobs.min(todo.len()) {
            let state = Arc::clone(&state);
            let (exe, bar, children) = (&exe, &bar, &children);
            workers.push(scope.spawn(move || loop {
                let (lock, cv) = &*state;
                let mut st = lock.lock().expect("experiment state");
                // The first queued run whose dependencies are all finished.
                let next = loop {
                    if children.stopping().is_some() {
                        break None;
                    }
                    let ready =
                        st.queue.iter().position(|&k| plan[k].deps.iter().all(|&d| experiment::is_done(out, &plan[d])));
                    match ready {
                        Some(pos) => break st.queue.remove(pos),
                        None if st.queue.is_empty() => break None,
                        None if st.running == 0 => {
                            // Waiting on a run that failed (or belongs to another shard).
                            st.blocked = true;
                            break None;
                        }
                        None => st = cv.wait(st).expect("experiment state"),
                    }
                };
                let Some(k) = next else {
                    cv.notify_all();
                    return;
                };
                st.running += 1;
                drop(st);
                let r = &plan[k];
                bar.set_message(r.id.clone());
                let result = run_one(exe, r, out, children);
                let mut st = lock.lock().expect("experiment state");
                st.running -= 1;
                match result {
                    Outcome::Done => bar.inc(1),
                    Outcome::Stopped => st.stopped += 1,
                    Outcome::Failed(why, log) => {
                        st.failed.push((format!("{} ({why})", r.id), log));
                        bar.inc(1);
                    }
                }
                cv.notify_all();
            }));
        }
        // Forward a stop to the children, and wake workers waiting for a dependency.
        while workers.iter().any(|w| !w.is_finished()) {
            if let (Some(sig), None) = (signals::received(), children.stopping()) {
                eprintln!("{} received: stopping the running runs (each saves its state)", signals::name(sig));
                children.stop_all(sig);
                state.1.notify_all();
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    });
    bar.finish_and_clear();
    let st = state.0.lock().expect("experiment state");
    if let Some(sig) = children.stopping() {
        eprintln!(
            "stopped by {}: {} run(s) stopped with their state saved, {} not started; run the same command again to continue",
            signals::name(sig),
            st.stopped,
            st.queue.len()
        );
        for (id, log) in &st.failed {
            eprintln!("  failed: {id} (log: {})", log.display());
        }
        std::process::exit(signals::exit_code(sig));
    }
    let mut failed = st.failed.clone();
    if st.blocked {
        for &k in &st.queue {
            failed.push((format!("{} (not started: a dependency did not finish)", plan[k].id), out.join("logs")));
        }
    }
    Ok(failed)
}

/// One run as a subprocess. A run that was interrupted after saving a training state (a kill,
/// Ctrl-C, a preempted shard) is continued with `--resume`; anything else left over is removed
/// and the run starts again. A run directory another process holds (its lock) is not touched.
fn run_one(exe: &Path, r: &Run, out: &Path, children: &Children) -> Outcome {
    let dir = out.join(&r.id);
    let log = out.join("logs").join(format!("{}.log", r.id.replace('/', "__")));
    let _ = std::fs::create_dir_all(log.parent().unwrap_or(out));
    let _ = std::fs::create_dir_all(dir.parent().unwrap_or(out));
    let failed = |why: String| Outcome::Failed(why, log.clone());
    let spawn = |args: &[String]| -> Outcome {
        let Ok(file) = std::fs::OpenOptions::new().create(true).append(true).open(&log) else {
            return failed(format!("cannot open {}", log.display()));
        };
        let Ok(err) = file.try_clone() else { return failed(format!("cannot open {}", log.display())) };
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .env("RAYON_NUM_THREADS", "1")
            .env("CANDLE_NUM_THREADS", "1")
            .stdin(Stdio::null())
            .stdout(file)
            .stderr(err);
        Children::configure(&mut cmd);
        let mut child = match children.spawn(&mut cmd) {
            Ok(c) => c,
            Err(e) => return failed(format!("cannot start {}: {e}", exe.display())),
        };
        let status = child.wait();
        children.ended(child.id());
        match status.map(|s| s.code()) {
            Ok(Some(0)) => Outcome::Done,
            Ok(Some(c)) if c == signals::exit_code(signals::SIGINT) || c == signals::exit_code(signals::SIGTERM) => {
                Outcome::Stopped
            }
            Ok(Some(c)) => failed(format!("exit code {c}")),
            Ok(None) => failed("killed by a signal".into()),
            Err(e) => failed(format!("wait: {e}")),
        }
    };
    // Whether another process writes the run now (a run of an experiment still going, or a
    // `chrono train` by hand): then it is neither resumed nor removed.
    let busy = |dir: &Path| -> Option<String> {
        if !dir.is_dir() {
            return None;
        }
        RunLock::acquire(dir, "run").err().map(|e| format!("{e:#}"))
    };
    if let Some(why) = busy(&dir) {
        return failed(why);
    }
    if dir.join("state").is_dir() && dir.join("config.toml").is_file() {
        let resume = vec![r.args[0].clone(), "--resume".to_string(), dir.display().to_string()];
        match spawn(&resume) {
            Outcome::Failed(..) if children.stopping().is_none() => {}
            done_or_stopped => return done_or_stopped,
        }
    }
    if children.stopping().is_some() {
        return Outcome::Stopped;
    }
    if dir.exists() {
        if let Some(why) = busy(&dir) {
            return failed(why);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    spawn(&r.args)
}
