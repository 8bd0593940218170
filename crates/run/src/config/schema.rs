//! The TOML schema: typed sections with strict keys and their defaults, and the run file a
//! resolved config is written back as (`Config::to_run_toml`).
use super::*;

/// What `chrono train` trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// One MADDPG on one task (`tasks.task`).
    #[default]
    Maddpg,
    /// Domain randomization pre-training: one MADDPG on episodes of random training tasks.
    Dr,
    /// Reptile-MADDPG pre-training on the training tasks.
    Meta,
}

impl Kind {
    /// The name as a config writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Maddpg => "maddpg",
            Kind::Dr => "dr",
            Kind::Meta => "meta",
        }
    }
}

/// Which learner a run trains: chrono's MADDPG (the paper's) or MAPPO (crates/mappo).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerKind {
    /// MADDPG, with `[maddpg]`, `[schedule]`, `[train]`, `[pretrain]` and `[finetune]`.
    #[default]
    Maddpg,
    /// MAPPO on the batched world, with `[mappo]`, `[mappo-train]`, `[mappo-finetune]` and,
    /// for META / DR pre-training, `[mappo-pretrain]` beside the shared `[pretrain]`.
    Mappo,
}

impl LearnerKind {
    /// The name as a config writes it.
    pub fn name(&self) -> &'static str {
        match self {
            LearnerKind::Maddpg => "maddpg",
            LearnerKind::Mappo => "mappo",
        }
    }

    /// The top-level sections that only this learner reads (`[pretrain]` is both learners':
    /// epochs, tasks per epoch, the meta step).
    pub fn sections(&self) -> &'static [&'static str] {
        match self {
            LearnerKind::Maddpg => &["maddpg", "schedule", "train", "finetune"],
            LearnerKind::Mappo => &["mappo", "mappo-train", "mappo-finetune", "mappo-pretrain"],
        }
    }

    /// Every learner a config can name.
    pub const ALL: [LearnerKind; 2] = [LearnerKind::Maddpg, LearnerKind::Mappo];

    /// The learner whose own section `section` is, if any ([`LearnerKind::sections`]).
    pub fn owner_of(section: &str) -> Option<LearnerKind> {
        Self::ALL.into_iter().find(|l| l.sections().contains(&section))
    }

    /// Whether `section` is the own section of a learner other than this one.
    pub fn is_foreign(&self, section: &str) -> bool {
        Self::owner_of(section).is_some_and(|l| l != *self)
    }

    fn is_maddpg(&self) -> bool {
        *self == LearnerKind::Maddpg
    }
}

/// `[run]`: what to run and its seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct RunSection {
    /// maddpg (one task, `[train]`), dr or meta (pre-training on the training tasks, `[pretrain]`).
    /// Default maddpg.
    pub kind: Kind,
    /// The learner: "maddpg" or "mappo". Default maddpg; not written when maddpg, so a MADDPG
    /// run file does not mention it.
    #[serde(skip_serializing_if = "LearnerKind::is_maddpg")]
    pub learner: LearnerKind,
    /// Run seed; every random stream derives from it. Default: drawn at random and recorded.
    pub seed: Option<u64>,
    /// Name of the run directory's prefix. Default: the config file's stem.
    pub name: Option<String>,
}

/// `[env]`: the scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct EnvSection {
    /// Agents (= landmarks), 2..=8. Default 3.
    pub agents: usize,
    /// Order-penalty coefficient beta, >= 0. Default 1.0.
    pub beta: f64,
    /// Minimum landmark separation at reset, m, in [0.3, 0.5]. Default 0.3.
    pub min_landmark_separation: f64,
    /// Steps per episode. Default 25.
    pub episode_len: usize,
    /// What the observation says about the order: "none" (the paper's), "inferred" (the
    /// precedent inferred from the episode's rewards) or "oracle" (the true one, an
    /// upper bound). Default "none"; not written when "none", so a run file of the paper's
    /// observation does not mention it.
    #[serde(skip_serializing_if = "is_none_context")]
    pub context: OrderContext,
    /// Append the direction to the agent's own landmark, sharp at the landmark, so an actor
    /// can come to rest on it precisely. Default false; not written when false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub goal_direction: bool,
}

fn is_none_context(c: &OrderContext) -> bool {
    *c == OrderContext::None
}

impl Default for EnvSection {
    fn default() -> Self {
        let s = ScenarioParams::default();
        EnvSection {
            agents: s.n_agents,
            beta: s.beta,
            min_landmark_separation: s.min_landmark_separation,
            episode_len: s.episode_len,
            context: s.context,
            goal_direction: s.goal_direction,
        }
    }
}

/// `[tasks]`: which orders to train and test on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct TasksSection {
    /// The task of a single-task (`maddpg`) run. Default 4.
    pub task: Option<usize>,
    /// Training task indices. Default: 0-3 for 3 agents (the paper), else all but the last third.
    pub train: Option<Vec<usize>>,
    /// Test task indices. Default: 4, 5 for 3 agents.
    pub test: Option<Vec<usize>>,
}

/// `[planner]`: the budget of the order-aware planner (the `planner` row of every run's
/// `references.csv`, `chrono rollout --policy planner`). Defaults: [`PlannerConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct PlannerSection {
    /// Candidate action sequences scored per CEM round, 1..=65536.
    pub samples: usize,
    /// Steps planned ahead (cut at the episode's end), 1..=1000.
    pub horizon: usize,
    /// CEM rounds per step, 1..=100.
    pub iterations: usize,
    /// Best candidates the sampling is refit to, 1..=samples.
    pub elites: usize,
    /// Spread of the sampling at the start of every step, action units, in (0, 2].
    pub init_std: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        let p = PlannerConfig::default();
        PlannerSection {
            samples: p.samples,
            horizon: p.horizon,
            iterations: p.iterations,
            elites: p.elites,
            init_std: p.init_std,
        }
    }
}

impl PlannerSection {
    /// The planner's config (validated where it is built, [`PlannerConfig::init`]).
    pub fn config(&self) -> PlannerConfig {
        PlannerConfig {
            samples: self.samples,
            horizon: self.horizon,
            iterations: self.iterations,
            elites: self.elites,
            init_std: self.init_std,
        }
    }
}

/// The budget of a MAPPO run, in PPO iterations: `[mappo-train]` (`chrono train`) and
/// `[mappo-finetune]` (`chrono eval`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct MappoBudget {
    /// PPO iterations of the run; the learning rate anneals to 0 over them. Default 1,400 for
    /// training (93-121 CPU s at 256 worlds, docs/experiments/how-fast-does-mappo-train.md),
    /// 20 for fine-tuning.
    pub iterations: u64,
    /// Iterations between evaluation rows (a row is also written before the first). Default
    /// 20 for training, 1 for fine-tuning.
    pub eval_every: u64,
    /// Iterations between saved states (`--resume`); 0 = none but the first and the one
    /// written when stopped. Default 100 for training, 5 for fine-tuning.
    pub checkpoint_every: u64,
    /// First iterations of the run that update only the value, the actor held
    /// ([`chrono_mappo::Mappo::set_actor_updates`]): a pre-trained value, fit to other orders,
    /// first learns this order's returns, so that its advantages do not pull a good start
    /// down. They count in `iterations` and in the learning-rate anneal. Default 0.
    pub value_warmup: u64,
    /// `[mappo-finetune]` only: the log standard deviation the fine-tuning's actor starts
    /// exploring with, in place of the start's own (a pre-training can end with a small std,
    /// e.g. 0.2 for META or 0.03 for DR at N = 4, beta 3, too little to find a new order's
    /// behaviour). The mean action, and so the zero-shot evaluation, is unchanged. In
    /// [-10, 2]; default: the start's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_std: Option<f64>,
}

impl Default for MappoBudget {
    fn default() -> Self {
        MappoBudget { iterations: 1400, eval_every: 20, checkpoint_every: 100, value_warmup: 0, log_std: None }
    }
}

impl MappoBudget {
    /// `[mappo-finetune]`'s defaults: 20 iterations (128,000 env steps at 256 worlds), an
    /// evaluation after each.
    pub fn finetune() -> Self {
        MappoBudget { iterations: 20, eval_every: 1, checkpoint_every: 5, value_warmup: 0, log_std: None }
    }

    /// `[mappo-finetune]` as read: the keys it sets over [`MappoBudget::finetune`]'s defaults
    /// (a struct-level serde default would fill the keys it leaves out with training's).
    fn finetune_keys<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields, rename_all = "kebab-case")]
        struct Keys {
            iterations: Option<u64>,
            eval_every: Option<u64>,
            checkpoint_every: Option<u64>,
            value_warmup: Option<u64>,
            log_std: Option<f64>,
        }
        let k = Keys::deserialize(d)?;
        let f = MappoBudget::finetune();
        Ok(MappoBudget {
            iterations: k.iterations.unwrap_or(f.iterations),
            eval_every: k.eval_every.unwrap_or(f.eval_every),
            checkpoint_every: k.checkpoint_every.unwrap_or(f.checkpoint_every),
            value_warmup: k.value_warmup.unwrap_or(f.value_warmup),
            log_std: k.log_std,
        })
    }

    /// Check the values; an error is `(dotted key, value, what is allowed)` under `section`.
    pub fn validate(&self, section: &str) -> std::result::Result<(), (String, String, String)> {
        if self.iterations < 1 {
            return Err((format!("{section}.iterations"), self.iterations.to_string(), "must be at least 1".into()));
        }
        if self.eval_every < 1 {
            return Err((format!("{section}.eval-every"), self.eval_every.to_string(), "must be at least 1".into()));
        }
        if self.value_warmup >= self.iterations {
            return Err((
                format!("{section}.value-warmup"),
                self.value_warmup.to_string(),
                format!("must be less than {section}.iterations = {}", self.iterations),
            ));
        }
        if let Some(ls) = self.log_std {
            if section != "mappo-finetune" {
                return Err((
                    format!("{section}.log-std"),
                    ls.to_string(),
                    "only a fine-tuning restarts the exploration ([mappo-finetune]); a run from random weights starts at mappo.log-std-init".into(),
                ));
            }
            if !(ls.is_finite() && (-10.0..=2.0).contains(&ls)) {
                return Err((format!("{section}.log-std"), ls.to_string(), "must be in [-10, 2]".into()));
            }
        }
        Ok(())
    }
}

/// `[mappo-pretrain]`: what is MAPPO's own in a META / DR pre-training run (`run.kind = "meta"`
/// or `"dr"` with `run.learner = "mappo"`); the epochs, tasks per epoch, evaluation, meta step
/// and Adam moments between inner loops are `[pretrain]`'s, as for MADDPG.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct MappoPretrain {
    /// PPO iterations on each chosen task per epoch: META's inner loop (K), and DR's
    /// iterations per chosen task, so both see the same env steps. 1..=10,000. Default 5.
    pub iterations: u64,
}

impl Default for MappoPretrain {
    fn default() -> Self {
        MappoPretrain { iterations: 5 }
    }
}

impl MappoPretrain {
    /// Largest inner loop accepted: at configs/meta-mappo.toml's 128 worlds, 32 M env steps per
    /// task per epoch, far past any inner loop a Reptile step needs.
    const MAX_ITERATIONS: u64 = 10_000;

    /// Check the values; an error is `(dotted key, value, what is allowed)`.
    pub fn validate(&self) -> std::result::Result<(), (String, String, String)> {
        if !(1..=Self::MAX_ITERATIONS).contains(&self.iterations) {
            return Err((
                "mappo-pretrain.iterations".into(),
                self.iterations.to_string(),
                format!("must be between 1 and {}", Self::MAX_ITERATIONS),
            ));
        }
        Ok(())
    }
}

/// A whole config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct Config {
    /// `[run]`
    pub run: RunSection,
    /// `[env]`
    pub env: EnvSection,
    /// `[tasks]`
    pub tasks: TasksSection,
    /// `[train]`
    pub train: TrainConfig,
    /// `[schedule]`
    pub schedule: Schedule,
    /// `[eval]`
    pub eval: EvalConfig,
    /// `[pretrain]` (kinds dr and meta, both learners)
    pub pretrain: PretrainConfig,
    /// `[finetune]` (chrono eval)
    pub finetune: FinetuneConfig,
    /// `[maddpg]`
    pub maddpg: MaddpgConfig,
    /// `[mappo]` (learner mappo)
    pub mappo: MappoConfig,
    /// `[mappo-train]`: the budget of a MAPPO `chrono train` run, in PPO iterations.
    pub mappo_train: MappoBudget,
    /// `[mappo-finetune]`: the budget of a MAPPO `chrono eval` run, in PPO iterations.
    #[serde(default = "MappoBudget::finetune", deserialize_with = "MappoBudget::finetune_keys")]
    pub mappo_finetune: MappoBudget,
    /// `[mappo-pretrain]`: MAPPO's inner loop of a META / DR pre-training run.
    pub mappo_pretrain: MappoPretrain,
    /// `[planner]`
    pub planner: PlannerSection,
}

/// [`Config`] as a run directory's config.toml writes it: every section the run's learner
/// reads, none of the other learner's (so that the file parses back under the check that a
/// config names only its learner's sections), in [`Config`]'s order.
#[derive(Serialize)]
#[serde(rename_all = "kebab-case")]
struct RunView<'a> {
    run: &'a RunSection,
    env: &'a EnvSection,
    tasks: &'a TasksSection,
    #[serde(skip_serializing_if = "Option::is_none")]
    train: Option<&'a TrainConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    schedule: Option<&'a Schedule>,
    eval: &'a EvalConfig,
    #[serde(skip_serializing_if = "Option::is_none")]
    pretrain: Option<&'a PretrainConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    finetune: Option<&'a FinetuneConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    maddpg: Option<&'a MaddpgConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mappo: Option<&'a MappoConfig>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mappo_train: Option<&'a MappoBudget>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mappo_finetune: Option<&'a MappoBudget>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mappo_pretrain: Option<&'a MappoPretrain>,
    planner: &'a PlannerSection,
}

impl Config {
    /// The TOML of a run directory's config.toml: the resolved config with the sections of the
    /// run's learner only ([`LearnerKind::sections`]); a MAPPO run writes `[pretrain]` and
    /// `[mappo-pretrain]` only when it pre-trains.
    pub fn to_run_toml(&self) -> Result<String, toml::ser::Error> {
        let (d, p) = (self.run.learner == LearnerKind::Maddpg, self.run.learner == LearnerKind::Mappo);
        let pre = p && self.run.kind != Kind::Maddpg;
        let view = RunView {
            run: &self.run,
            env: &self.env,
            tasks: &self.tasks,
            train: d.then_some(&self.train),
            schedule: d.then_some(&self.schedule),
            eval: &self.eval,
            pretrain: (d || pre).then_some(&self.pretrain),
            finetune: d.then_some(&self.finetune),
            maddpg: d.then_some(&self.maddpg),
            mappo: p.then_some(&self.mappo),
            mappo_train: p.then_some(&self.mappo_train),
            mappo_finetune: p.then_some(&self.mappo_finetune),
            mappo_pretrain: pre.then_some(&self.mappo_pretrain),
            planner: &self.planner,
        };
        toml::to_string(&view)
    }
}
