//! The plan of an experiment (the paper's protocol): which runs, their run directories, their
//! commands and dependencies, and how they are split into shards.

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::{Deserialize, Serialize};

use crate::usage::Usage;

/// `[experiment]` of `configs/paper.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct ExperimentConfig {
    /// Name (the default output directory is `runs/<name>`).
    pub name: String,
    /// Pre-training seeds per method. Default 5 (paper 4.3).
    pub seeds: u64,
    /// First seed; seeds are `base-seed .. base-seed + seeds`. Default 1.
    pub base_seed: u64,
    /// META pre-training config, relative to the experiment file. Default `meta.toml`.
    pub meta: PathBuf,
    /// DR pre-training config, relative to the experiment file. Default `dr.toml`.
    pub dr: PathBuf,
    /// Test tasks to fine-tune on. Default [4, 5].
    pub test_tasks: Vec<usize>,
    /// Also fine-tune from random weights (RANDOM). Default true.
    pub random: bool,
    /// `--set` overrides for every run (e.g. `"env.beta=0"`).
    pub set: Vec<String>,
    /// `--set` overrides for the fine-tuning runs only.
    pub finetune_set: Vec<String>,
    /// Columns of the tables, in fine-tuning env steps. Default the paper's 0, 2000, 4000, 6000, 10000.
    pub table_steps: Vec<u64>,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            name: "experiment".into(),
            seeds: 5,
            base_seed: 1,
            meta: "meta.toml".into(),
            dr: "dr.toml".into(),
            test_tasks: vec![4, 5],
            random: true,
            set: vec![],
            finetune_set: vec![],
            table_steps: chrono_report::PAPER_STEPS.to_vec(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    experiment: ExperimentConfig,
}

/// Read an experiment file; the config paths inside it are resolved against its folder.
pub fn load(path: &Path) -> Result<ExperimentConfig> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| Usage(format!("--config {name}: cannot read: {e}")))?;
    let f: File =
        toml::from_str(&text).map_err(|e| Usage(format!("{name}: {}", e.message().trim().replace('\n', " "))))?;
    let mut c = f.experiment;
    if c.seeds == 0 {
        return Err(Usage(format!("{name}: experiment.seeds = 0: must be at least 1")).into());
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    for (key, p) in [("experiment.meta", &mut c.meta), ("experiment.dr", &mut c.dr)] {
        *p = dir.join(&*p);
        if !p.is_file() {
            return Err(Usage(format!("{name}: {key} = {}: no such file", p.display())).into());
        }
    }
    Ok(c)
}

/// Resolve and validate every config the plan would run, before any run starts: the META and
/// DR configs with `set` (pre-training) and with `set` + `finetune-set` (fine-tuning), and every
/// test task against the agent count. A misspelled key or a task that does not exist fails here,
/// naming the experiment file and the key, instead of after an hour of pre-training.
pub fn validate(c: &ExperimentConfig, name: &str) -> Result<()> {
    let finetune: Vec<String> = c.set.iter().chain(&c.finetune_set).cloned().collect();
    for (m, cfg) in [("experiment.meta", &c.meta), ("experiment.dr", &c.dr)] {
        let what = |e: anyhow::Error| Usage(format!("{name}: {m} = {}: {e:#}", cfg.display()));
        let pre = crate::config::load(cfg, &c.set).map_err(what)?;
        crate::config::load(cfg, &finetune).map_err(what)?.for_finetuning();
        let n = pre.env.scenario.n_agents;
        for &t in &c.test_tasks {
            if let Err(e) = chrono_env::Task::from_index(n, t) {
                return Err(Usage(format!("{name}: experiment.test-tasks: task {t}: {e}")).into());
            }
        }
    }
    Ok(())
}

/// One run of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Its id and run directory below the experiment directory, e.g. `finetune/meta/task4/s1`.
    pub id: String,
    /// `chrono` arguments (the `--out` is the run directory).
    pub args: Vec<String>,
    /// Plan indices this run needs finished first.
    pub deps: Vec<usize>,
    /// Runs of one seed share a group: they go to the same shard.
    pub group: u64,
}

/// A run is finished when its checkpoint exists (written last, atomically).
pub fn is_done(out: &Path, run: &Run) -> bool {
    out.join(&run.id).join(crate::cmd_train::CHECKPOINT).is_file()
}

/// The whole plan, in dependency order (pre-trainings before their fine-tunings). With
/// `pretrained` (another experiment's directory) there are no pre-training runs: the
/// fine-tunings start from that directory's `pretrain/` checkpoints.
pub fn plan(c: &ExperimentConfig, out: &Path, pretrained: Option<&Path>) -> Vec<Run> {
    let mut runs = Vec::new();
    let sets = |extra: &[String]| -> Vec<String> {
        c.set.iter().chain(extra).flat_map(|s| ["--set".to_string(), s.clone()]).collect()
    };
    for seed in c.base_seed..c.base_seed + c.seeds {
        // Per method: the checkpoint its fine-tunings start from, and the plan index of the run
        // that writes it (none when it comes from `pretrained`).
        let mut pre: Vec<(&str, PathBuf, Option<usize>)> = Vec::new();
        for (m, cfg) in [("meta", &c.meta), ("dr", &c.dr)] {
            let id = format!("pretrain/{m}/s{seed}");
            if let Some(dir) = pretrained {
                pre.push((m, dir.join(&id).join(crate::cmd_train::CHECKPOINT), None));
                continue;
            }
            let mut args = vec!["train".into(), "--config".into(), cfg.display().to_string()];
            args.extend(["--seed".into(), seed.to_string(), "--out".into(), out.join(&id).display().to_string()]);
            // The experiment runs jobs in parallel itself: one thread per run.
            args.extend(["--set".into(), "pretrain.threads=1".into()]);
            args.extend(sets(&[]));
            pre.push((m, out.join(&id).join(crate::cmd_train::CHECKPOINT), Some(runs.len())));
            runs.push(Run { id, args, deps: vec![], group: seed });
        }
        for &task in &c.test_tasks {
            let starts = pre.iter().map(|(m, ck, dep)| (*m, Some((ck, *dep))));
            for (m, start) in starts.chain(c.random.then_some(("random", None))) {
                let id = format!("finetune/{m}/task{task}/s{seed}");
                let mut args = vec!["eval".into(), "--task".into(), task.to_string()];
                let mut deps = vec![];
                match start {
                    Some((ck, dep)) => {
                        deps.extend(dep);
                        args.extend(["--checkpoint".into(), ck.display().to_string()]);
                    }
                    None => {
                        args.extend(["--init".into(), "random".into(), "--config".into(), c.meta.display().to_string()])
                    }
                }
                args.extend(["--seed".into(), seed.to_string(), "--out".into(), out.join(&id).display().to_string()]);
                args.extend(sets(&c.finetune_set));
                runs.push(Run { id, args, deps, group: seed });
            }
        }
    }
    runs
}

/// `i/n` from `--shard`, else from Slurm (`SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`), else
/// from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`, with the count in `CHRONO_SHARDS`).
pub fn shard(arg: Option<&str>) -> Result<Option<(u64, u64)>> {
    let parse = |what: &str, i: &str, n: &str| -> Result<(u64, u64)> {
        let bad = || Usage(format!("{what} {i}/{n}: must be i/n with 0 <= i < n"));
        let (i, n): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if n == 0 || i >= n {
            return Err(bad().into());
        }
        Ok((i, n))
    };
    if let Some(s) = arg {
        let (i, n) = s.split_once('/').ok_or_else(|| Usage(format!("--shard {s}: must be i/n, e.g. 0/4")))?;
        return parse("--shard", i, n).map(Some);
    }
    let var = |k: &str| std::env::var(k).ok();
    if let (Some(i), Some(n)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        // Slurm arrays may start at any index; `--array=0-N` is what scripts/slurm_array.sh uses.
        let min: u64 = var("SLURM_ARRAY_TASK_MIN").and_then(|m| m.parse().ok()).unwrap_or(0);
        let i: u64 = i.parse().map_err(|_| Usage(format!("SLURM_ARRAY_TASK_ID={i}: not a number")))?;
        return parse("SLURM_ARRAY_TASK_ID/COUNT", &(i - min.min(i)).to_string(), &n).map(Some);
    }
    if let Some(i) = var("JOB_COMPLETION_INDEX") {
        let n = var("CHRONO_SHARDS").ok_or_else(|| {
            Usage("JOB_COMPLETION_INDEX is set: set CHRONO_SHARDS to the Job's completions too".into())
        })?;
        return parse("JOB_COMPLETION_INDEX/CHRONO_SHARDS", &i, &n).map(Some);
    }
    Ok(None)
}

/// The plan indices of shard `i` of `n`: whole seed groups, so no run waits on another shard.
pub fn shard_indices(plan: &[Run], shard: Option<(u64, u64)>) -> Vec<usize> {
    let groups: Vec<u64> = {
        let mut g: Vec<u64> = plan.iter().map(|r| r.group).collect();
        g.dedup();
        g
    };
    (0..plan.len())
        .filter(|&k| match shard {
            None => true,
            Some((i, n)) => groups.iter().position(|&g| g == plan[k].group).unwrap() as u64 % n == i,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ExperimentConfig {
        ExperimentConfig { meta: "m.toml".into(), dr: "d.toml".into(), ..Default::default() }
    }

    #[test]
    fn the_paper_plan_has_10_pretrainings_and_30_finetunings() {
        let p = plan(&cfg(), Path::new("out"), None);
        assert_eq!(p.iter().filter(|r| r.id.starts_with("pretrain/")).count(), 10);
        assert_eq!(p.iter().filter(|r| r.id.starts_with("finetune/")).count(), 30);
        for (k, r) in p.iter().enumerate() {
            assert!(r.deps.iter().all(|&d| d < k), "dependencies come first: {}", r.id);
        }
        let ft = p.iter().find(|r| r.id == "finetune/dr/task5/s3").unwrap();
        assert_eq!(p[ft.deps[0]].id, "pretrain/dr/s3");
    }

    #[test]
    fn shards_cover_the_plan_exactly_once() {
        let p = plan(&cfg(), Path::new("out"), None);
        for n in 1..=7 {
            let mut all: Vec<usize> = (0..n).flat_map(|i| shard_indices(&p, Some((i, n)))).collect();
            all.sort();
            assert_eq!(all, (0..p.len()).collect::<Vec<_>>(), "n = {n}");
            for i in 0..n {
                for k in shard_indices(&p, Some((i, n))) {
                    for &d in &p[k].deps {
                        assert!(shard_indices(&p, Some((i, n))).contains(&d), "dependency in another shard");
                    }
                }
            }
        }
    }

    #[test]
    fn a_plan_on_pretrained_checkpoints_only_fine_tunes() {
        let p = plan(&cfg(), Path::new("out"), Some(Path::new("runs/paper")));
        assert_eq!(p.len(), 30);
        assert!(p.iter().all(|r| r.id.starts_with("finetune/") && r.deps.is_empty()));
        let ft = p.iter().find(|r| r.id == "finetune/dr/task5/s3").unwrap();
        let ck = ft.args.iter().position(|a| a == "--checkpoint").map(|i| ft.args[i + 1].clone());
        assert_eq!(ck.as_deref(), Some("runs/paper/pretrain/dr/s3/checkpoint.safetensors"));
        let random = p.iter().find(|r| r.id == "finetune/random/task4/s1").unwrap();
        assert!(random.args.contains(&"--init".to_string()));
    }

    #[test]
    fn shard_arguments() {
        assert_eq!(shard(Some("1/4")).unwrap(), Some((1, 4)));
        assert!(shard(Some("4/4")).is_err());
        assert!(shard(Some("x")).is_err());
    }
}

/// Every file shipped in configs/ and experiments/ loads and validates the way `chrono train`, `chrono eval` and
/// `chrono experiment` would read it, so a renamed key or an out-of-range value in a config a
/// user runs by name fails here rather than minutes into their run.
#[cfg(test)]
mod shipped_configs {
    use super::*;
    use crate::config;

    fn shipped() -> Vec<PathBuf> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files: Vec<PathBuf> = ["configs", "experiments"]
            .iter()
            .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap())
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        files
    }

    #[test]
    fn every_shipped_config_loads() {
        let files = shipped();
        assert!(files.len() >= 20, "configs/ and experiments/ hold the shipped configs: {files:?}");
        let mut experiments = 0;
        for path in &files {
            let text = std::fs::read_to_string(path).unwrap();
            let table: toml::Table = text.parse().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if !table.contains_key("experiment") {
                let r = config::load(path, &[]).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                r.for_finetuning();
                continue;
            }
            experiments += 1;
            let c = load(path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            validate(&c, &path.display().to_string()).unwrap_or_else(|e| panic!("{e:#}"));
            assert!(!plan(&c, Path::new("out"), None).is_empty(), "{}", path.display());
        }
        assert!(experiments >= 10, "{experiments} experiment files");
    }
}
