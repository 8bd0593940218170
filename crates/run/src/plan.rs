//! The plan of an experiment (the paper's protocol): which runs, their run directories, their
//! commands and dependencies, and how they are split into shards.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{self, Config, ConfigError, Flag, Resolved};
use crate::dir::{CHECKPOINT, CONFIG};
use crate::error::{Error, Result, Usage};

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
    /// Columns of the tables, in fine-tuning env steps, each within the fine-tuning budget
    /// (checked when planning). Default the paper's 0, 2000, 4000, 6000, 10000.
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
    let text = chrono_files::read_input(path, crate::config::CONFIG_LIMIT)
        .map_err(|e| match e {
            chrono_files::Error::Io { cause, .. } => Usage(format!("--config {name}: cannot read: {cause}")),
            e => Usage(format!("--config {e}")),
        })
        .and_then(|b| String::from_utf8(b).map_err(|_| Usage(format!("--config {name}: not UTF-8"))))?;
    let f: File =
        toml::from_str(&text).map_err(|e| Usage(format!("{name}: {}", crate::config::explain(e.message()))))?;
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

/// The methods that pre-train, and the name of their config in `OUT/configs/`.
pub(crate) const METHODS: [&str; 2] = ["meta", "dr"];

/// A config one kind of the plan's runs reads, resolved when the experiment plans and written
/// whole (every key, defaults filled in) to `OUT/configs/<file>`: the runs start from these
/// files with `--config`, so nothing the experiment overrides reaches a run as text to be
/// parsed again.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// Its file name in `OUT/configs/`, e.g. `meta-pretrain.toml`.
    pub file: String,
    /// The typed config.
    pub config: Config,
}

/// `OUT/configs/<file>`.
pub(crate) fn config_path(out: &Path, file: &str) -> PathBuf {
    out.join("configs").join(file)
}

fn pretrain_file(m: &str) -> String {
    format!("{m}-pretrain.toml")
}

fn finetune_file(m: &str) -> String {
    format!("{m}-finetune.toml")
}

const RANDOM_FILE: &str = "random-finetune.toml";

/// Resolve and validate every config the plan runs, before any run starts, and return them:
/// per method, its pre-training config (`experiment.meta` / `experiment.dr` with `set`, one
/// thread per run) and its fine-tuning config (what the pre-training run's config becomes with
/// `set` + `finetune-set`; with `pretrained`, that experiment's pre-training run config), and
/// the RANDOM baseline's (`experiment.meta` with `set` + `finetune-set`). Every test task is
/// checked against the agent count. A misspelled key or a task that does not exist fails here,
/// naming the experiment file and the key, instead of after an hour of pre-training.
pub fn resolve(c: &ExperimentConfig, name: &str, pretrained: Option<&Path>) -> Result<Vec<RunConfig>> {
    let finetune: Vec<String> = c.set.iter().chain(&c.finetune_set).cloned().collect();
    let mut out = Vec::new();
    for (m, key, cfg) in [(METHODS[0], "experiment.meta", &c.meta), (METHODS[1], "experiment.dr", &c.dr)] {
        let what = |e: ConfigError| Error::Usage(format!("{name}: {key} = {}: {e}", cfg.display()));
        // The experiment runs jobs in parallel itself: one thread per run.
        let threads =
            Flag::new(format!("{name}: one thread per run"), &["pretrain.threads"], |c| c.pretrain.threads = 1);
        let pre = config::load(cfg, &c.set, &[threads]).map_err(what)?;
        let n = pre.env.scenario.n_agents;
        for &t in &c.test_tasks {
            if let Err(e) = chrono_env::Task::from_index(n, t) {
                return Err(Usage(format!("{name}: experiment.test-tasks: task {t}: {e}")).into());
            }
        }
        let ft = match pretrained {
            None => {
                let text = pre.cfg.to_run_toml().map_err(|e| crate::fault!("serialize {m}'s config: {e}"))?;
                config::parse(&pretrain_file(m), &text, &c.finetune_set, &[]).map_err(what)?
            }
            Some(dir) => pretrained_config(c, dir, m, &finetune, name)?,
        };
        ft.clone().for_finetuning();
        if pretrained.is_none() {
            out.push(RunConfig { file: pretrain_file(m), config: pre.cfg });
        }
        out.push(RunConfig { file: finetune_file(m), config: ft.cfg });
    }
    if c.random {
        let what = |e: ConfigError| Error::Usage(format!("{name}: experiment.meta = {}: {e}", c.meta.display()));
        let random = config::load(&c.meta, &finetune, &[]).map_err(what)?;
        random.clone().for_finetuning();
        out.push(RunConfig { file: RANDOM_FILE.into(), config: random.cfg });
    }
    check_table_steps(c, &out, name)?;
    Ok(out)
}

/// The env steps a fine-tuning run of `cfg` plays, and how they are counted (for messages):
/// MADDPG's `finetune.episodes` of `env.episode-len` steps (a gate's comparison episodes count
/// in them), MAPPO's `mappo-finetune.iterations` of `mappo.envs` worlds for
/// `mappo.rollout-steps` steps.
fn finetune_budget(cfg: &Config) -> (u64, String) {
    match cfg.run.learner {
        config::LearnerKind::Maddpg => {
            let (episodes, len) = (cfg.finetune.episodes, cfg.env.episode_len as u64);
            (episodes.saturating_mul(len), format!("finetune.episodes = {episodes} x env.episode-len = {len}"))
        }
        config::LearnerKind::Mappo => {
            let (k, m) = (cfg.mappo_finetune.iterations, &cfg.mappo);
            (
                k.saturating_mul(m.env_steps_per_iteration()),
                format!(
                    "mappo-finetune.iterations = {k} x mappo.envs = {} x mappo.rollout-steps = {}",
                    m.envs, m.rollout_steps
                ),
            )
        }
    }
}

/// Every column of the tables (`experiment.table-steps`, in fine-tuning env steps) within every
/// fine-tuning's budget ([`finetune_budget`]): a column past the end of the curves is otherwise
/// found by the report, after every run of the experiment has finished.
fn check_table_steps(c: &ExperimentConfig, configs: &[RunConfig], name: &str) -> Result<()> {
    for rc in configs {
        let Some(method) = rc.file.strip_suffix("-finetune.toml") else { continue };
        let (budget, how) = finetune_budget(&rc.config);
        if let Some(step) = c.table_steps.iter().find(|&&s| s > budget) {
            return Err(Usage(format!(
                "{name}: experiment.table-steps = {:?}: {step} is beyond the fine-tuning budget of {budget} env steps ({how}, {method}'s fine-tuning); every column must be at most {budget}",
                c.table_steps
            ))
            .into());
        }
    }
    Ok(())
}

/// The fine-tuning config of method `m` over another experiment's pre-training: its first
/// seed's run config with `sets`, checked to be every seed's (apart from the seed itself), as
/// one file stands for them all.
fn pretrained_config(c: &ExperimentConfig, dir: &Path, m: &str, sets: &[String], name: &str) -> Result<Resolved> {
    let run = |seed: u64| dir.join("pretrain").join(m).join(format!("s{seed}")).join(CONFIG);
    let load = |seed: u64| -> Result<Resolved> {
        let p = run(seed);
        if !p.is_file() {
            return Err(Usage(format!("--pretrained {}: {} is missing", dir.display(), p.display())).into());
        }
        config::load(&p, sets, &[]).map_err(|e| Usage(format!("{name}: --pretrained {}: {e}", dir.display())).into())
    };
    let first = load(c.base_seed)?;
    let unseeded = |mut cfg: Config| {
        cfg.run.seed = None;
        cfg
    };
    for seed in c.base_seed + 1..c.base_seed + c.seeds {
        if unseeded(load(seed)?.cfg) != unseeded(first.cfg.clone()) {
            return Err(Usage(format!(
                "--pretrained {}: {} and {} differ in more than run.seed: the fine-tunings of one method share one config",
                dir.display(),
                run(c.base_seed).display(),
                run(seed).display()
            ))
            .into());
        }
    }
    Ok(first)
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
    out.join(&run.id).join(CHECKPOINT).is_file()
}

/// The whole plan, in dependency order (pre-trainings before their fine-tunings). Each run
/// reads its config from `OUT/configs/` ([`resolve`]); its seed, task, start and run directory
/// are its flags. With `pretrained` (another experiment's directory) there are no pre-training
/// runs: the fine-tunings start from that directory's `pretrain/` checkpoints.
pub fn plan(c: &ExperimentConfig, out: &Path, pretrained: Option<&Path>) -> Vec<Run> {
    let mut runs = Vec::new();
    let config = |file: &str| ["--config".to_string(), config_path(out, file).display().to_string()];
    for seed in c.base_seed..c.base_seed + c.seeds {
        // Per method: the checkpoint its fine-tunings start from, and the plan index of the run
        // that writes it (none when it comes from `pretrained`).
        let mut pre: Vec<(&str, PathBuf, Option<usize>)> = Vec::new();
        for m in METHODS {
            let id = format!("pretrain/{m}/s{seed}");
            if let Some(dir) = pretrained {
                pre.push((m, dir.join(&id).join(CHECKPOINT), None));
                continue;
            }
            let mut args = vec!["train".to_string()];
            args.extend(config(&pretrain_file(m)));
            args.extend(["--seed".into(), seed.to_string(), "--out".into(), out.join(&id).display().to_string()]);
            pre.push((m, out.join(&id).join(CHECKPOINT), Some(runs.len())));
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
                        args.extend(config(&finetune_file(m)));
                    }
                    None => {
                        args.extend(["--init".into(), "random".into()]);
                        args.extend(config(RANDOM_FILE));
                    }
                }
                args.extend(["--seed".into(), seed.to_string(), "--out".into(), out.join(&id).display().to_string()]);
                runs.push(Run { id, args, deps, group: seed });
            }
        }
    }
    runs
}

/// The task ids of a Slurm array spec, as given to `sbatch --array`: comma-separated ids and
/// ranges `a-b` with an optional step `a-b:s`, and an optional `%N` limit (ignored), sorted.
pub(crate) fn array_ids(spec: &str) -> Result<Vec<u64>> {
    let bad = |why: &str| Usage(format!("--array {spec}: {why} (e.g. 0-6:2, 0,3 or 1-3,8%2)"));
    let body = spec.split('%').next().unwrap_or("").trim();
    let num = |t: &str| t.trim().parse::<u64>().map_err(|_| bad(&format!("`{t}` is not a task id")));
    let mut ids = Vec::new();
    for part in body.split(',') {
        let (range, step) = match part.split_once(':') {
            Some((r, st)) => (r, num(st)?),
            None => (part, 1),
        };
        if step == 0 {
            return Err(bad("a step of 0").into());
        }
        match range.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    return Err(bad(&format!("range {a}-{b} is empty")).into());
                }
                ids.extend((a..=b).step_by(step as usize));
            }
            None => ids.push(num(range)?),
        }
    }
    ids.sort_unstable();
    ids.dedup();
    Ok(ids)
}

/// What [`shard`] reads from the environment (a map, so tests need not set variables).
pub trait Env {
    /// The variable `key`, if set.
    fn var(&self, key: &str) -> Option<String>;
}

/// The process environment.
pub struct ProcessEnv;

impl Env for ProcessEnv {
    fn var(&self, key: &str) -> Option<String> {
        std::env::var(key).ok()
    }
}

/// `i/n` from `--shard`, else from a Slurm array (the task's position among the array's task
/// ids: steps, lists and offsets alike; the ids from `SLURM_ARRAY_TASK_MIN/MAX/STEP`, or from
/// `array` (`--array`, the spec of the whole array) for a list those cannot describe, and for a
/// task resubmitted on its own, `sbatch --array=2`, which must keep its place in the whole
/// array), else from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`, with the count in
/// `CHRONO_SHARDS`).
pub fn shard(arg: Option<&str>, array: Option<&str>, env: &dyn Env) -> Result<Option<(u64, u64)>> {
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
    if env.var("SLURM_ARRAY_TASK_ID").is_some() {
        let num = |k: &str| -> Result<Option<u64>> {
            match env.var(k) {
                None => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|_| Usage(format!("{k}={v}: not a number")).into()),
            }
        };
        let id = num("SLURM_ARRAY_TASK_ID")?.expect("set");
        let count = num("SLURM_ARRAY_TASK_COUNT")?;
        let ids = match array {
            Some(spec) => array_ids(spec)?,
            None => {
                let (min, max, step) =
                    (num("SLURM_ARRAY_TASK_MIN")?, num("SLURM_ARRAY_TASK_MAX")?, num("SLURM_ARRAY_TASK_STEP")?);
                let (Some(min), Some(max)) = (min, max) else {
                    return Err(Usage(format!(
                        "SLURM_ARRAY_TASK_ID={id} without SLURM_ARRAY_TASK_MIN/MAX: pass the array's spec, --array SPEC (the value given to sbatch --array)"
                    ))
                    .into());
                };
                let step = step.unwrap_or(1).max(1);
                let ids: Vec<u64> = (min..=max).step_by(step as usize).collect();
                if count.is_some_and(|c| c != ids.len() as u64) {
                    return Err(Usage(format!(
                        "SLURM_ARRAY_TASK_COUNT={} but SLURM_ARRAY_TASK_MIN/MAX/STEP = {min}/{max}/{step} span {} ids: the array is a list; pass its spec, --array SPEC (the value given to sbatch --array, e.g. --array 0,3)",
                        count.unwrap_or(0),
                        ids.len()
                    ))
                    .into());
                }
                ids
            }
        };
        let i = ids
            .iter()
            .position(|&t| t == id)
            .ok_or_else(|| Usage(format!("SLURM_ARRAY_TASK_ID={id} is not one of the array's task ids {ids:?}")))?;
        return Ok(Some((i as u64, ids.len() as u64)));
    }
    if array.is_some() {
        return Err(Usage("--array: only under a Slurm array (SLURM_ARRAY_TASK_ID is not set)".into()).into());
    }
    if let Some(i) = env.var("JOB_COMPLETION_INDEX") {
        let n = env.var("CHRONO_SHARDS").ok_or_else(|| {
            Usage("JOB_COMPLETION_INDEX is set: set CHRONO_SHARDS to the Job's completions too".into())
        })?;
        return parse("JOB_COMPLETION_INDEX/CHRONO_SHARDS", &i, &n).map(Some);
    }
    Ok(None)
}

/// Runs at once: `--jobs`, else the CPUs Slurm gave the task (`SLURM_CPUS_PER_TASK`), else the
/// cores of the machine.
pub fn jobs(arg: Option<usize>, env: &dyn Env) -> Result<usize> {
    if let Some(j) = arg {
        if j == 0 {
            return Err(Usage("--jobs 0: must be at least 1".into()).into());
        }
        return Ok(j);
    }
    if let Some(v) = env.var("SLURM_CPUS_PER_TASK") {
        return match v.trim().parse::<usize>() {
            Ok(j) if j > 0 => Ok(j),
            _ => Err(Usage(format!("SLURM_CPUS_PER_TASK={v}: not a positive number; pass --jobs N")).into()),
        };
    }
    Ok(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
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

    struct Vars(Vec<(&'static str, &'static str)>);
    impl Env for Vars {
        fn var(&self, key: &str) -> Option<String> {
            self.0.iter().find(|(k, _)| *k == key).map(|(_, v)| v.to_string())
        }
    }

    fn slurm(id: &'static str, count: &'static str, min: &'static str, max: &'static str, step: &'static str) -> Vars {
        Vars(vec![
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_COUNT", count),
            ("SLURM_ARRAY_TASK_MIN", min),
            ("SLURM_ARRAY_TASK_MAX", max),
            ("SLURM_ARRAY_TASK_STEP", step),
        ])
    }

    #[test]
    fn shard_arguments() {
        let none = Vars(vec![]);
        assert_eq!(shard(Some("1/4"), None, &none).unwrap(), Some((1, 4)));
        assert!(shard(Some("4/4"), None, &none).is_err());
        assert!(shard(Some("x"), None, &none).is_err());
        assert_eq!(shard(None, None, &none).unwrap(), None);
        assert!(shard(None, Some("0,3"), &none).unwrap_err().to_string().contains("only under a Slurm array"));
    }

    #[test]
    fn a_slurm_task_is_its_position_among_the_array_task_ids() {
        // --array=0-6:2 (what Slurm 22.05 sets): ids 0, 2, 4, 6.
        for (id, i) in [("0", 0), ("2", 1), ("4", 2), ("6", 3)] {
            let id: &'static str = id;
            assert_eq!(shard(None, None, &slurm(id, "4", "0", "6", "2")).unwrap(), Some((i, 4)), "id {id}");
        }
        // --array=1-7:3 (offset and step): ids 1, 4, 7.
        assert_eq!(shard(None, None, &slurm("7", "3", "1", "7", "3")).unwrap(), Some((2, 3)));
        // --array=5-8: an offset.
        assert_eq!(shard(None, None, &slurm("5", "4", "5", "8", "1")).unwrap(), Some((0, 4)));
        // --array=0,3: Slurm sets MIN 0, MAX 3, STEP 1, COUNT 2, which no range describes.
        let e = shard(None, None, &slurm("3", "2", "0", "3", "1")).unwrap_err().to_string();
        assert!(e.contains("the array is a list; pass its spec, --array SPEC"), "{e}");
        assert_eq!(shard(None, Some("0,3"), &slurm("3", "2", "0", "3", "1")).unwrap(), Some((1, 2)));
        assert_eq!(shard(None, Some("0,3%1"), &slurm("0", "2", "0", "3", "1")).unwrap(), Some((0, 2)));
        // Task 2 of --array=0-6:2 resubmitted alone (sbatch --array=2) keeps its shard.
        assert_eq!(shard(None, Some("0-6:2"), &slurm("2", "1", "2", "2", "1")).unwrap(), Some((1, 4)));
        let e = shard(None, Some("0,4"), &slurm("3", "2", "0", "3", "1")).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID=3 is not one of the array's task ids [0, 4]"), "{e}");
        let e = shard(None, None, &slurm("x", "2", "0", "3", "1")).unwrap_err().to_string();
        assert!(e.contains("SLURM_ARRAY_TASK_ID=x: not a number"), "{e}");
        // --shard wins over the environment.
        assert_eq!(shard(Some("0/2"), None, &slurm("6", "4", "0", "6", "2")).unwrap(), Some((0, 2)));
        // Kubernetes.
        let k8s = Vars(vec![("JOB_COMPLETION_INDEX", "2"), ("CHRONO_SHARDS", "3")]);
        assert_eq!(shard(None, None, &k8s).unwrap(), Some((2, 3)));
        assert!(shard(None, None, &Vars(vec![("JOB_COMPLETION_INDEX", "2")])).is_err());
    }

    #[test]
    fn array_specs() {
        assert_eq!(array_ids("0-6:2").unwrap(), [0, 2, 4, 6]);
        assert_eq!(array_ids("0,3").unwrap(), [0, 3]);
        assert_eq!(array_ids("1-3,8%2").unwrap(), [1, 2, 3, 8]);
        assert_eq!(array_ids("3,1,1").unwrap(), [1, 3]);
        for bad in ["", "a", "3-1", "0-6:0", "1-"] {
            assert!(array_ids(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn jobs_default_to_the_cpus_slurm_gave_the_task() {
        assert_eq!(jobs(Some(3), &Vars(vec![("SLURM_CPUS_PER_TASK", "1")])).unwrap(), 3);
        assert_eq!(jobs(None, &Vars(vec![("SLURM_CPUS_PER_TASK", "1")])).unwrap(), 1);
        assert!(jobs(None, &Vars(vec![("SLURM_CPUS_PER_TASK", "0")])).is_err());
        assert!(jobs(Some(0), &Vars(vec![])).is_err());
        assert!(jobs(None, &Vars(vec![])).unwrap() >= 1);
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
                let r = config::load(path, &[], &[]).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                r.for_finetuning();
                continue;
            }
            experiments += 1;
            let c = load(path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            let configs = resolve(&c, &path.display().to_string(), None).unwrap_or_else(|e| panic!("{e:#}"));
            assert_eq!(configs.len(), 4 + usize::from(c.random), "{}", path.display());
            // An experiment-wide `env.beta` reaches every run, a fine-tuning `finetune.reward`
            // every fine-tuning and no pre-training.
            let beta = c.set.iter().find_map(|s| s.strip_prefix("env.beta=")).map(|b| b.parse::<f64>().unwrap());
            let team = c.finetune_set.iter().any(|s| s == "finetune.reward=team");
            for rc in &configs {
                if let Some(b) = beta {
                    assert_eq!(rc.config.env.beta, b, "{}: {}", path.display(), rc.file);
                }
                let finetuning = !rc.file.ends_with("-pretrain.toml");
                assert_eq!(rc.config.pretrain.threads == 1, rc.file != RANDOM_FILE, "{}", rc.file);
                if team && finetuning {
                    assert_eq!(rc.config.finetune.reward, Some(chrono_meta::LearnReward::Team), "{}", rc.file);
                }
            }
            assert!(!plan(&c, Path::new("out"), None).is_empty(), "{}", path.display());
        }
        assert!(experiments >= 10, "{experiments} experiment files");
    }

    /// The resolved configs are what a run reads through the text path (the config file with
    /// `--set KEY=VALUE`s): a pre-training from `experiment.meta` with `set` and one thread, a
    /// fine-tuning from the pre-training run's config.toml with `set` and `finetune-set`, and
    /// with `pretrained`, from that experiment's run config; a pre-training whose seeds differ in
    /// anything but the seed is refused.
    #[test]
    fn resolved_configs_equal_the_text_overrides() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let c = load(&root.join("experiments/paper-beta3.0-plus.toml")).unwrap();
        assert!(!c.set.is_empty() && !c.finetune_set.is_empty());
        let got = resolve(&c, "plus", None).unwrap();
        let file = |f: &str| got.iter().find(|r| r.file == f).unwrap().config.clone();
        let mut sets = c.set.clone();
        sets.push("pretrain.threads=1".into());
        let pre = config::load(&c.dr, &sets, &[]).unwrap().cfg;
        assert_eq!(file("dr-pretrain.toml"), pre);
        let mut run = pre.clone();
        run.run.seed = Some(7);
        let both: Vec<String> = c.set.iter().chain(&c.finetune_set).cloned().collect();
        let ft = config::parse("run", &run.to_run_toml().unwrap(), &both, &[]).unwrap().cfg;
        let mut mine = file("dr-finetune.toml");
        mine.run.seed = Some(7);
        assert_eq!(mine, ft);
        assert_eq!(file(RANDOM_FILE), config::load(&c.meta, &both, &[]).unwrap().cfg);

        let dir = std::env::temp_dir().join(format!("chrono-plan-pretrained-{}", std::process::id()));
        for m in METHODS {
            for seed in c.base_seed..c.base_seed + c.seeds {
                let mut cfg = file(&pretrain_file(m));
                cfg.run.seed = Some(seed);
                let p = dir.join("pretrain").join(m).join(format!("s{seed}"));
                std::fs::create_dir_all(&p).unwrap();
                std::fs::write(p.join(CONFIG), cfg.to_run_toml().unwrap()).unwrap();
            }
        }
        let borrowed = resolve(&c, "plus", Some(&dir)).unwrap();
        assert_eq!(borrowed.len(), 3, "no pre-training configs");
        for rc in &borrowed {
            let mut a = rc.config.clone();
            a.run.seed = None;
            let mut b = file(&rc.file);
            b.run.seed = None;
            assert_eq!(a, b, "{}", rc.file);
        }
        let odd = dir.join("pretrain/meta/s2").join(CONFIG);
        let mut other = config::load(&odd, &[], &[]).unwrap().cfg;
        other.maddpg.hidden = 32;
        std::fs::write(&odd, other.to_run_toml().unwrap()).unwrap();
        let e = resolve(&c, "plus", Some(&dir)).unwrap_err().to_string();
        assert!(e.contains("differ in more than run.seed"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
