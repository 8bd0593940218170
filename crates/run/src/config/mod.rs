//! The config of `chrono train` / `chrono eval`, by role: the TOML schema ([`schema`]: typed
//! sections, strict keys, defaults, the run file), the overrides (`overrides`: `--set` and
//! typed flags), the suggestions (`suggestions`: "did you mean"), and the resolution
//! (`resolution`: validation by each value's owner, the built world). Here: reading a file
//! and the order they run in ([`parse`]), and the one error type, whose messages name the
//! file and line, the `--set` or the flag, the key, the value and what is allowed.

use std::path::Path;

mod overrides;
mod resolution;
pub mod schema;
mod suggestions;

pub use overrides::Flag;
use overrides::{apply_set, set_key};
pub use resolution::Resolved;
use resolution::{foreign_sections, resolve};
pub use schema::*;
pub(crate) use suggestions::explain;

use chrono_env::{EnvConfig, OrderContext, PlannerConfig, ScenarioParams, Split, Task, WorldSpec};
use chrono_maddpg::MaddpgConfig;
use chrono_mappo::MappoConfig;
use chrono_meta::{EvalConfig, FinetuneConfig, PretrainConfig, Schedule, TrainConfig};
use serde::{Deserialize, Serialize};

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// What is wrong with a config; every message names where the value came from (the file and
/// its line, the `--set`, or the flag) and the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The config file cannot be read.
    #[error("--config {path}: cannot read: {cause}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        cause: String,
    },
    /// Text that is not TOML or does not fit the schema; `origin` is `FILE:LINE` or the
    /// `--set` that gave it.
    #[error("{origin}: {message}")]
    Schema {
        /// Where the text came from.
        origin: String,
        /// What is wrong (with a "did you mean" for a misspelled key or value).
        message: String,
    },
    /// A value out of its range, from the file.
    #[error("{file}: {key} = {value}: {why}")]
    Invalid {
        /// The config file.
        file: String,
        /// The dotted key.
        key: String,
        /// The value.
        value: String,
        /// What is allowed.
        why: String,
    },
    /// A value out of its range that an override gave (`--set KEY=VALUE` or a flag).
    #[error("{origin}: {why}")]
    Override {
        /// The override as the user typed it.
        origin: String,
        /// The dotted key.
        key: String,
        /// What is allowed.
        why: String,
    },
    /// A combination of values that does not go together, from the file.
    #[error("{file}: {message}")]
    Conflict {
        /// The config file.
        file: String,
        /// The keys, the values and why.
        message: String,
    },
}

/// The largest config chrono reads (bytes): every preset is under 8 KiB; a file this large is
/// a mistake (a data set named as the config) and is refused unread.
pub(crate) const CONFIG_LIMIT: u64 = 1 << 20;

/// Read the config file `path`, apply `sets` (`--set KEY=VALUE`) and `flags`, validate.
pub fn load(path: &Path, sets: &[String], flags: &[Flag]) -> Result<Resolved, ConfigError> {
    let name = path.display().to_string();
    // A FIFO, a directory or a huge file named as the config is refused before it is read.
    let read = |cause: String| ConfigError::Read { path: name.clone(), cause };
    let bytes = chrono_files::read_input(path, CONFIG_LIMIT).map_err(|e| match e {
        chrono_files::Error::Refused { reason, .. } => read(reason),
        chrono_files::Error::Io { cause, .. } => read(cause.to_string()),
        e => read(e.to_string()),
    })?;
    let text = String::from_utf8(bytes).map_err(|_| read("not UTF-8".into()))?;
    parse(&name, &text, sets, flags)
}

/// Parse a config text (`name` in errors), apply `sets` and `flags`, validate.
pub fn parse(name: &str, text: &str, sets: &[String], flags: &[Flag]) -> Result<Resolved, ConfigError> {
    let schema = |origin: String, message: String| ConfigError::Schema { origin, message };
    let at_line =
        |e: &toml::de::Error| e.span().map(|s| format!("{name}:{}", line_of(text, s.start))).unwrap_or(name.into());
    let mut table: toml::Table =
        text.parse().map_err(|e: toml::de::Error| schema(at_line(&e), e.message().trim().to_string()))?;
    // The file alone first, so an error in it names its line.
    if let Err(e) = toml::from_str::<Config>(text) {
        return Err(schema(at_line(&e), explain(e.message())));
    }
    // One `--set` at a time, so that a bad value is reported with the `--set` that gave it
    // (serde's message for a bad enum value names neither the key nor the line).
    let mut origins: Vec<(String, String)> = Vec::new();
    for s in sets {
        let origin = format!("--set {s}");
        apply_set(&mut table, s).map_err(|why| schema(origin.clone(), why))?;
        if let Err(e) = Config::deserialize(toml::Value::Table(table.clone())) {
            return Err(schema(origin, explain(e.message())));
        }
        origins.push((set_key(s), origin));
    }
    let file_table: toml::Table = text.parse().unwrap_or_default();
    let mut cfg = Config::deserialize(toml::Value::Table(table.clone()))
        .map_err(|e| schema(name.into(), explain(e.message())))?;
    foreign_sections(name, text, &file_table, &table, sets, cfg.run.learner)?;
    for f in flags {
        let learner = cfg.run.learner;
        let of_other = |k: &&str| k.split('.').next().is_some_and(|s| learner.is_foreign(s));
        if !f.keys.is_empty() && f.keys.iter().all(of_other) {
            let section = f.keys[0].split('.').next().unwrap_or_default();
            let owner = LearnerKind::owner_of(section).map_or("other", |l| l.name());
            return Err(ConfigError::Override {
                origin: f.origin.clone(),
                key: f.keys[0].to_string(),
                why: format!(
                    "sets {}, a key of the {} learner; run.learner is \"{}\" (its budget: {})",
                    f.keys.join(", "),
                    owner,
                    learner.name(),
                    learner.sections().iter().map(|s| format!("[{s}]")).collect::<Vec<_>>().join(", ")
                ),
            });
        }
        (f.set)(&mut cfg);
        origins.extend(f.keys.iter().map(|k| (k.to_string(), f.origin.clone())));
    }
    resolve(cfg).map_err(|bad| bad.blame(name, &origins))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(name: &str, text: &str, sets: &[String]) -> Result<Resolved, ConfigError> {
        super::parse(name, text, sets, &[])
    }

    fn err(text: &str) -> String {
        parse("x.toml", text, &[]).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_file_the_key_and_the_range() {
        assert_eq!(err("[env]\nbeta = -1.0\n"), "x.toml: env.beta = -1: must be a finite number >= 0");
        assert_eq!(
            err("[run]\nseed = 1\n[env]\nbetta = 1.0\n"),
            "x.toml:4: unknown field `betta`, expected one of `agents`, `beta`, `min-landmark-separation`, `episode-len`, `context`, `goal-direction` (did you mean `beta`?)"
        );
        assert!(err("[pretrain]\ntask-per-epoch = 2\n").contains("(did you mean `tasks-per-epoch`?)"));
        assert!(!err("[env]\nzzzzzz = 1\n").contains("did you mean"));
        assert!(err("[tasks]\ntask = 6\n").starts_with("x.toml: tasks.task = 6: must be between 0 and 5"));
        assert!(err("[tasks]\ntrain = [0, 4]\n").contains("tasks.split.test = 4: is also a training task"));
        assert!(err("[maddpg]\ngamma = 1.5\n").contains("maddpg.gamma = 1.5"), "{}", err("[maddpg]\ngamma = 1.5\n"));
        assert!(err("[env\n").starts_with("x.toml:1:"), "{}", err("[env\n"));
        assert_eq!(err("[planner]\nsamples = 0\n"), "x.toml: planner.samples = 0: must be between 1 and 65536");
        assert_eq!(err("[planner]\nhorizon = 0\n"), "x.toml: planner.horizon = 0: must be between 1 and 1000");
        assert!(err("[planner]\nsamples = 4\n")
            .starts_with("x.toml: planner.elites = 8: must be between 1 and samples (4)"));
        assert!(err("[planner]\nsample = 4\n").contains("(did you mean `samples`?)"));
    }

    #[test]
    fn set_overrides_and_validates() {
        let r = parse("x.toml", "[env]\nbeta = 1.0\n", &["env.beta=2.5".into(), "train.episodes=7".into()]).unwrap();
        assert_eq!(r.cfg.env.beta, 2.5);
        assert_eq!(r.cfg.train.episodes, 7);
        assert!(parse("x.toml", "", &["env.beta=-3".into()]).is_err());
        assert!(parse("x.toml", "", &["env.nope=1".into()]).unwrap_err().to_string().contains("nope"));
        assert!(parse("x.toml", "", &["novalue".into()]).is_err());
        // --set over an old snake_case key replaces it instead of duplicating it.
        let r = parse("x.toml", "[maddpg]\nactor_lr = 0.01\n", &["maddpg.actor-lr=0.001".into()]).unwrap();
        assert_eq!(r.cfg.maddpg.actor_lr, 0.001);
        let e = parse("x.toml", "", &["run.seed=18446744073709551615".into()]).unwrap_err().to_string();
        assert_eq!(
            e,
            "--set run.seed=18446744073709551615: must be at most 9223372036854775807 (TOML integers are signed 64-bit)"
        );
        // A bad enum value names the --set that gave it (serde's message names no key).
        let sets = ["env.beta=2".to_string(), "maddpg.actor-prior=PD".into(), "env.agents=4".into()];
        let e = parse("x.toml", "", &sets).unwrap_err().to_string();
        assert_eq!(
            e,
            "--set maddpg.actor-prior=PD: unknown variant `PD`, expected one of `none`, `pd`, `scripted`, `scripted-exact` (did you mean `pd`?)"
        );
        let r = parse("x.toml", "", &["maddpg.actor-prior=pd".into()]).unwrap();
        assert_eq!(r.cfg.maddpg.actor_prior, chrono_maddpg::ActorPrior::Pd);
        let e = err("[maddpg]\nactor-prior = \"PD\"\n");
        assert!(e.starts_with("x.toml:2: unknown variant `PD`"), "{e}");
        // The scripted prior holds back at the context's wait distance: no context, an error.
        let e = parse("x.toml", "", &["maddpg.actor-prior=scripted".into()]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set maddpg.actor-prior=scripted: holds agents back") && e.contains("env.context"),
            "{e}"
        );
        let sets = [
            "maddpg.actor-prior=scripted".into(),
            "env.context=inferred".into(),
            "maddpg.actor-output-init=zero".into(),
        ];
        let r = parse("x.toml", "", &sets).unwrap();
        assert_eq!(r.cfg.maddpg.actor_output_init, chrono_maddpg::ActorOutputInit::Zero);
        let e = parse("x.toml", "", &["maddpg.actor-output-init=zeros".into()]).unwrap_err().to_string();
        assert!(e.contains("--set maddpg.actor-output-init=zeros: unknown variant `zeros`"), "{e}");
    }

    #[test]
    fn an_error_in_an_override_names_the_override_not_the_file() {
        let e = parse("x.toml", "", &["env.beta=-1".into()]).unwrap_err().to_string();
        assert_eq!(e, "--set env.beta=-1: must be a finite number >= 0");
        let flags = [Flag::new("--episodes 0", &["train.episodes"], |c| c.train.episodes = 0)];
        let e = super::parse("x.toml", "", &[], &flags).unwrap_err().to_string();
        assert_eq!(e, "--episodes 0: must be at least 1");
        // The file's own bad value still names the file.
        let e = parse("x.toml", "[env]\nbeta = -1.0\n", &["env.agents=3".into()]).unwrap_err().to_string();
        assert_eq!(e, "x.toml: env.beta = -1: must be a finite number >= 0");
        let e = parse("x.toml", "", &["env=3".into()]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set env=3: `env` is a section of keys, not a value; set one of its keys, e.g. --set env."),
            "{e}"
        );
        let e = err("env = 3\n");
        assert!(e.ends_with("expected a table of keys"), "{e}");
        let e = parse("x.toml", "", &["env.context=orcale".into()]).unwrap_err().to_string();
        assert_eq!(
            e,
            "--set env.context=orcale: unknown variant `orcale`, expected one of `none`, `inferred`, `oracle` (did you mean `oracle`?)"
        );
    }

    #[test]
    fn resolved_config_round_trips() {
        let r = parse("x.toml", "[run]\nseed = 3\n", &[]).unwrap();
        let text = r.cfg.to_run_toml().unwrap();
        let again = parse("y.toml", &text, &[]).unwrap();
        assert_eq!(again.cfg, r.cfg);
    }

    #[test]
    fn a_mappo_config_round_trips_without_the_other_learners_sections() {
        let r = parse("x.toml", "[run]\nlearner = \"mappo\"\nseed = 2\n[mappo]\nenvs = 8\n", &[]).unwrap();
        assert_eq!((r.cfg.run.learner, r.cfg.mappo.envs), (LearnerKind::Mappo, 8));
        let text = r.cfg.to_run_toml().unwrap();
        assert!(
            text.contains("[mappo-finetune]") && !text.contains("[maddpg]") && !text.contains("[schedule]"),
            "{text}"
        );
        assert_eq!(parse("y.toml", &text, &[]).unwrap().cfg, r.cfg);
        // A MADDPG run's file does not mention the learner or MAPPO's sections.
        let text = parse("x.toml", "", &[]).unwrap().cfg.to_run_toml().unwrap();
        assert!(!text.contains("learner") && !text.contains("mappo"), "{text}");
        let e = parse("x.toml", "[run]\nlearner = \"mappo\"\n\n[schedule]\nwarmup = 5\n", &[]).unwrap_err().to_string();
        assert!(e.starts_with("x.toml:4: [schedule] is a section of the maddpg learner"), "{e}");
        let e = parse("x.toml", "[mappo]\nenvs = 8\n", &[]).unwrap_err().to_string();
        assert!(
            e.starts_with("x.toml:1: [mappo] is a section of the mappo learner, and run.learner is \"maddpg\""),
            "{e}"
        );
        let e = parse("x.toml", "", &["run.learner=mapo".into()]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set run.learner=mapo: unknown variant `mapo`") && e.ends_with("(did you mean `mappo`?)"),
            "{e}"
        );
        let sets = ["run.learner=mappo".to_string(), "mappo-train.iterations=0".into()];
        let e = parse("x.toml", "", &sets).unwrap_err().to_string();
        assert_eq!(e, "--set mappo-train.iterations=0: must be at least 1");
        // A [mappo-finetune] that sets one key keeps the fine-tuning defaults of the others.
        let sets = ["run.learner=mappo".to_string(), "mappo-finetune.eval-every=2".into()];
        let b = parse("x.toml", "", &sets).unwrap().cfg.mappo_finetune;
        assert_eq!(b, MappoBudget { eval_every: 2, ..MappoBudget::finetune() });
        let e =
            parse("x.toml", "[run]\nlearner = \"mappo\"\n[mappo-finetune]\nevery = 2\n", &[]).unwrap_err().to_string();
        assert!(e.starts_with("x.toml:4") && e.contains("every"), "{e}");
        let sets = ["run.learner=mappo".to_string(), "mappo-finetune.log-std=-1.0".into()];
        assert_eq!(parse("x.toml", "", &sets).unwrap().cfg.mappo_finetune.log_std, Some(-1.0));
        let sets = ["run.learner=mappo".to_string(), "mappo-train.log-std=-1.0".into()];
        let e = parse("x.toml", "", &sets).unwrap_err().to_string();
        assert!(e.starts_with("--set mappo-train.log-std=-1.0: only a fine-tuning"), "{e}");
        let sets = ["run.learner=mappo".to_string(), "mappo-finetune.log-std=3".into()];
        let e = parse("x.toml", "", &sets).unwrap_err().to_string();
        assert_eq!(e, "--set mappo-finetune.log-std=3: must be in [-10, 2]");
        let sets = ["run.learner=mappo".to_string(), "mappo-finetune.value-warmup=20".into()];
        let e = parse("x.toml", "", &sets).unwrap_err().to_string();
        assert_eq!(e, "--set mappo-finetune.value-warmup=20: must be less than mappo-finetune.iterations = 20");
    }

    #[test]
    fn a_mappo_pretraining_reads_pretrain_and_mappo_pretrain() {
        let meta = "[run]\nlearner = \"mappo\"\nkind = \"meta\"\nseed = 2\n[pretrain]\nepochs = 7\n[mappo-pretrain]\niterations = 3\n";
        let r = parse("x.toml", meta, &[]).unwrap();
        assert_eq!((r.cfg.pretrain.epochs, r.cfg.mappo_pretrain.iterations), (7, 3));
        let text = r.cfg.to_run_toml().unwrap();
        assert!(
            text.contains("[pretrain]") && text.contains("[mappo-pretrain]") && !text.contains("[maddpg]"),
            "{text}"
        );
        assert_eq!(parse("y.toml", &text, &[]).unwrap().cfg, r.cfg);
        // A single-task MAPPO run's file has neither.
        let one = parse("x.toml", "[run]\nlearner = \"mappo\"\n", &[]).unwrap().cfg.to_run_toml().unwrap();
        assert!(!one.contains("pretrain"), "{one}");
        let e = parse("x.toml", meta, &["mappo-pretrain.iterations=0".into()]).unwrap_err().to_string();
        assert_eq!(e, "--set mappo-pretrain.iterations=0: must be between 1 and 10000");
        let e = err(&meta.replace("iterations = 3", "iterations = 0"));
        assert_eq!(e, "x.toml: mappo-pretrain.iterations = 0: must be between 1 and 10000");
        let e = parse("x.toml", meta, &["pretrain.inner-episodes=4".into()]).unwrap_err().to_string();
        assert!(
            e.starts_with("--set pretrain.inner-episodes=4: MADDPG's inner loop")
                && e.contains("mappo-pretrain.iterations"),
            "{e}"
        );
        let e = err(&meta.replace("epochs = 7\n", "epochs = 7\ntargets = \"per-task\"\n"));
        assert!(e.contains("pretrain.targets = \"per-task\": MAPPO has no target networks"), "{e}");
        let e = parse("x.toml", meta, &["pretrain.tasks-per-epoch=5".into()]).unwrap_err().to_string();
        assert!(e.starts_with("--set pretrain.tasks-per-epoch=5: must be between 1 and 4"), "{e}");
        // MAPPO's inner loop in a MADDPG run is the user's mix-up.
        let e = err("[run]\nkind = \"meta\"\n\n[mappo-pretrain]\niterations = 3\n");
        assert!(
            e.starts_with(
                "x.toml:4: [mappo-pretrain] is a section of the mappo learner, and run.learner is \"maddpg\""
            ),
            "{e}"
        );
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]
        /// No input makes the parser panic: it returns a config or an error.
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            let _ = parse("fuzz.toml", &text, &[]);
        }

        /// Config-shaped text with arbitrary values: an error or a config, never a panic.
        #[test]
        fn config_shaped_text_never_panics(
            key in prop::sample::select(vec!["env.beta", "env.agents", "tasks.task", "maddpg.gamma", "schedule.warmup", "pretrain.tasks-per-epoch", "eval.episodes", "tasks.train"]),
            value in prop::sample::select(vec!["-1", "0", "1e308", "nan", "inf", "\"x\"", "[1, 2, 99]", "[]", "18446744073709551615", "3.5", "true"]),
        ) {
            let (table, k) = key.split_once('.').unwrap();
            let _ = parse("fuzz.toml", &format!("[{table}]\n{k} = {value}\n"), &[]);
            let _ = parse("fuzz.toml", "", &[format!("{key}={value}")]);
        }

        /// A valid config survives a round trip through its resolved TOML.
        #[test]
        fn valid_configs_round_trip(
            agents in 2usize..=5,
            beta in 0.0f64..4.0,
            seed in 0..=i64::MAX as u64,
            warmup in 1usize..5000,
            gamma in 0.0f64..0.999,
            episodes in 1u64..10_000,
        ) {
            let sets = vec![
                format!("env.agents={agents}"),
                format!("env.beta={beta:?}"),
                format!("run.seed={seed}"),
                format!("schedule.warmup={warmup}"),
                format!("maddpg.gamma={gamma:?}"),
                format!("train.episodes={episodes}"),
                "tasks.task=0".to_string(),
            ];
            let r = parse("x.toml", "", &sets).unwrap();
            let text = r.cfg.to_run_toml().unwrap();
            let again = parse("y.toml", &text, &[]).unwrap();
            prop_assert_eq!(again.cfg, r.cfg);
        }
    }
}
