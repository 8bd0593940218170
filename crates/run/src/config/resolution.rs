//! From a parsed config to a [`Resolved`] one: the learner's sections only, every value
//! validated by the crate that owns it, the world and the planner built; a failure is a
//! [`Bad`] until [`super::parse`] tells it where its value came from.
use super::suggestions::{dotted, explain_value};
use super::*;

/// A config with everything derived from it resolved.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The config, with defaults filled in (written to the run directory).
    pub cfg: Config,
    /// The world.
    pub env: EnvConfig,
    /// The split.
    pub split: Split,
    /// The single-task run's task.
    pub task: Task,
    /// The planner's budget.
    pub planner: PlannerConfig,
}

/// A section of the learner the config does not train with, written by the file (named with
/// its line) or by a `--set` (named): the user's mix-up, not a default. `table` is the file
/// with every `--set` applied.
pub(super) fn foreign_sections(
    name: &str,
    text: &str,
    file: &toml::Table,
    table: &toml::Table,
    sets: &[String],
    learner: LearnerKind,
) -> Result<(), ConfigError> {
    let line_of_section = |section: &str| {
        text.lines().position(|l| {
            let l = l.trim_start();
            [
                format!("[{section}]"),
                format!("[{section}."),
                format!("{section}."),
                format!("{section} "),
                format!("{section}="),
            ]
            .iter()
            .any(|p| l.starts_with(p.as_str()))
        })
    };
    // The file's first such section (by line), else the first `--set` that wrote one.
    let in_file = file.keys().filter(|s| learner.is_foreign(s)).min_by_key(|s| line_of_section(s));
    let (section, origin) = match in_file {
        Some(s) => {
            (s.clone(), line_of_section(s).map(|l| format!("{name}:{}", l + 1)).unwrap_or_else(|| name.to_string()))
        }
        None => {
            let set = sets.iter().find_map(|set| {
                let key = set_key(set);
                let first = key.split('.').next().unwrap_or_default().to_string();
                (learner.is_foreign(&first) && table.contains_key(&first)).then_some((first, set))
            });
            match set {
                Some((s, set)) => (s, format!("--set {set}")),
                None => return Ok(()),
            }
        }
    };
    let Some(other) = LearnerKind::owner_of(&section) else {
        return Ok(());
    };
    let own = learner.sections().iter().map(|s| format!("[{s}]")).collect::<Vec<_>>().join(", ");
    Err(ConfigError::Schema {
        origin,
        message: format!(
            "[{section}] is a section of the {} learner, and run.learner is \"{}\" (its sections: {own}); remove it, or set run.learner = \"{}\"",
            other.name(),
            learner.name(),
            other.name()
        ),
    })
}

/// A validation failure before it is told where its value came from.
pub(super) enum Bad {
    /// `key = value: why`.
    Value { key: String, value: String, why: String },
    /// Keys that do not go together; the message names them.
    Conflict { key: String, message: String },
}

impl Bad {
    /// The error naming the override that set `key` last, else the file.
    pub(super) fn blame(self, file: &str, origins: &[(String, String)]) -> ConfigError {
        let key = match &self {
            Bad::Value { key, .. } | Bad::Conflict { key, .. } => key.replace('_', "-"),
        };
        let origin = origins.iter().rev().find(|(k, _)| *k == key).map(|(_, o)| o.clone());
        match (self, origin) {
            (Bad::Value { key, why, .. }, Some(origin)) => {
                ConfigError::Override { origin, key, why: explain_value(&why) }
            }
            (Bad::Conflict { key, message }, Some(origin)) => {
                let why = message.split_once(": ").map_or(message.as_str(), |(_, why)| why).to_string();
                ConfigError::Override { origin, key, why }
            }
            (Bad::Value { key, value, why }, None) => {
                ConfigError::Invalid { file: file.into(), key, value, why: explain_value(&why) }
            }
            (Bad::Conflict { message, .. }, None) => ConfigError::Conflict { file: file.into(), message },
        }
    }

    /// A library's range error about a key of `section` (its name is the key inside the
    /// section, or already the whole dotted key).
    fn from_env(section: &str, e: chrono_env::EnvError) -> Bad {
        match e {
            chrono_env::EnvError::OutOfRange { name, value, allowed } => {
                Bad::Value { key: dotted(section, &name), value, why: allowed }
            }
            other => Bad::Value { key: section.into(), value: String::new(), why: other.to_string() },
        }
    }

    fn from_maddpg(e: chrono_maddpg::Error) -> Bad {
        match e {
            chrono_maddpg::Error::InvalidConfig { field, value, expected } => {
                Bad::Value { key: field.to_string(), value, why: expected.to_string() }
            }
            other => Bad::Value { key: "maddpg".into(), value: String::new(), why: other.to_string() },
        }
    }

    fn from_mappo(e: chrono_mappo::Error) -> Bad {
        match e {
            chrono_mappo::Error::InvalidConfig { field, value, expected } => {
                Bad::Value { key: field.to_string(), value, why: expected }
            }
            other => Bad::Value { key: "mappo".into(), value: String::new(), why: other.to_string() },
        }
    }

    fn from_meta(e: chrono_meta::Error) -> Bad {
        match e {
            chrono_meta::Error::InvalidConfig { field, value, expected } => {
                Bad::Value { key: field.to_string(), value, why: expected.to_string() }
            }
            chrono_meta::Error::Maddpg(e) => Bad::from_maddpg(e),
            chrono_meta::Error::Env(e) => Bad::from_env("", e),
            other => Bad::Value { key: String::new(), value: String::new(), why: other.to_string() },
        }
    }
}

impl Resolved {
    /// The config as `chrono eval` fine-tunes with it: `[finetune]`'s fine-tuning-only values
    /// ([`FinetuneConfig::apply`]) put into `[maddpg]` and `[schedule]`.
    /// Idempotent, so a fine-tuning run directory's config.toml (written after this) resumes
    /// with the same values.
    pub fn for_finetuning(mut self) -> Self {
        let c = &mut self.cfg;
        c.finetune.apply(&mut c.maddpg, &mut c.schedule);
        self
    }
}

pub(super) fn resolve(cfg: Config) -> Result<Resolved, Bad> {
    let e = &cfg.env;
    let context = e.context;
    let sp = ScenarioParams {
        n_agents: e.agents,
        beta: e.beta,
        min_landmark_separation: e.min_landmark_separation,
        episode_len: e.episode_len,
        context,
        goal_direction: e.goal_direction,
    };
    // The team size first: the default split depends on it.
    sp.validate().map_err(|er| Bad::from_env("env", er))?;
    let n = e.agents;
    let default = Split::default_for(n);
    let split = Split {
        train: cfg.tasks.train.clone().unwrap_or(default.train),
        test: cfg.tasks.test.clone().unwrap_or(default.test),
    };
    split.validate(n).map_err(|er| Bad::from_env("tasks", er))?;
    let task_idx = cfg.tasks.task.unwrap_or(*split.test.first().unwrap_or(&0));
    // The scenario is checked above, so what is left to fault is the task.
    let (env, task) = WorldSpec { scenario: sp, task: task_idx }.resolve().map_err(|er| Bad::from_env("tasks", er))?;
    cfg.maddpg.validate().map_err(Bad::from_maddpg)?;
    let prior = cfg.maddpg.actor_prior;
    if matches!(prior, chrono_maddpg::ActorPrior::Scripted | chrono_maddpg::ActorPrior::ScriptedExact)
        && sp.context == OrderContext::None
    {
        return Err(Bad::Conflict {
            key: "maddpg.actor-prior".into(),
            message: format!(
                "maddpg.actor-prior = \"{}\": holds agents back at the order context's wait distance, so it needs env.context = \"inferred\" or \"oracle\" (env.context is \"none\")",
                prior.name()
            ),
        });
    }
    cfg.schedule.validate().map_err(Bad::from_meta)?;
    cfg.train.validate().map_err(Bad::from_meta)?;
    cfg.eval.validate().map_err(Bad::from_meta)?;
    // `[pretrain]` only matters to pre-training runs (a 2-agent single-task run has one training
    // task, fewer than the default 3 per epoch).
    if cfg.run.kind != Kind::Maddpg {
        cfg.pretrain.validate(split.train.len()).map_err(Bad::from_meta)?;
    }
    cfg.finetune.validate().map_err(Bad::from_meta)?;
    if cfg.run.learner == LearnerKind::Mappo {
        validate_mappo(&cfg)?;
    }
    let planner = cfg.planner.config();
    planner.validate().map_err(|er| Bad::from_env("planner", er))?;
    Ok(Resolved { env, split, task, planner, cfg })
}

/// What a MAPPO run needs beyond `[mappo]`'s own ranges: rollouts of whole episodes (so that every iteration, and so every saved state, begins at an
/// episode's start), its budgets, and for pre-training no `[pretrain]` key of MADDPG's alone.
pub(super) fn validate_mappo(cfg: &Config) -> Result<(), Bad> {
    let conflict = |key: &str, message: String| Bad::Conflict { key: key.into(), message };
    if cfg.run.kind != Kind::Maddpg {
        let (p, d) = (&cfg.pretrain, PretrainConfig::default());
        if p.inner_episodes != d.inner_episodes {
            return Err(conflict(
                "pretrain.inner-episodes",
                format!(
                    "pretrain.inner-episodes = {}: MADDPG's inner loop in episodes; run.learner = \"mappo\" counts it in PPO iterations (mappo-pretrain.iterations)",
                    p.inner_episodes
                ),
            ));
        }
        if p.targets != d.targets {
            return Err(conflict(
                "pretrain.targets",
                "pretrain.targets = \"per-task\": MAPPO has no target networks (remove the key)".into(),
            ));
        }
        cfg.mappo_pretrain.validate().map_err(|(key, value, why)| Bad::Value { key, value, why })?;
        // META's meta step moves theta's parameters only; the normalizers' statistics of its
        // inner learners would have no theta to go to. (DR's theta is its one learner.)
        if cfg.run.kind == Kind::Meta {
            let m = &cfg.mappo;
            let on =
                [("mappo.obs-norm", m.obs_norm), ("mappo.value-norm", m.value_norm != chrono_mappo::ValueNorm::Off)];
            if let Some((key, _)) = on.into_iter().find(|(_, on)| *on) {
                return Err(conflict(
                    key,
                    format!("{key}: not built for run.kind = \"meta\" (the meta step has no statistics to move); remove it or use run.kind = \"dr\""),
                ));
            }
        }
    }
    cfg.mappo.validate().map_err(Bad::from_mappo)?;
    let (steps, len) = (cfg.mappo.rollout_steps, cfg.env.episode_len);
    if steps % len != 0 {
        return Err(Bad::Value {
            key: "mappo.rollout-steps".into(),
            value: steps.to_string(),
            why: format!("must be a multiple of env.episode-len ({len}): every rollout is whole episodes"),
        });
    }
    cfg.mappo_train.validate("mappo-train").map_err(|(key, value, why)| Bad::Value { key, value, why })?;
    cfg.mappo_finetune.validate("mappo-finetune").map_err(|(key, value, why)| Bad::Value { key, value, why })
}
