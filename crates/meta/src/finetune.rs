//! Meta-testing: fine-tune a pre-trained (or random) MADDPG on one unseen task, evaluating on that
//! task every few episodes. It is single-task training ([`crate::train`]) started from the
//! pre-trained weights with a fresh replay buffer.

use chrono_env::{Env, Task};
use chrono_maddpg::Maddpg;
use serde::{Deserialize, Serialize};

use crate::error::{check, Result};
use crate::evaluate::EvalConfig;
use crate::learner::{Learner, Schedule};
use crate::state::TrainState;
use crate::train::{train_from, EvalRow, Reporter, TrainConfig};

/// The fine-tuning protocol. A TOML `[finetune]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct FinetuneConfig {
    /// Fine-tuning episodes. Default 400 (paper 4.3: 10,000 steps).
    pub episodes: u64,
    /// Episodes between evaluations (and one at step 0). Default 5 (paper 4.3).
    pub eval_every: u64,
    /// Start from zeroed Adam moments (true) or the checkpoint's (false). Default true: theta's
    /// moments belong to no task.
    pub reset_optimizer: bool,
    /// Copy the online weights into the target networks first (true) or keep the checkpoint's
    /// targets (false). Default false.
    pub sync_targets: bool,
    /// Episodes between saved training states (`chrono eval --resume`); 0 = none but the first
    /// and the one written when stopped. Default 100.
    pub checkpoint_every: u64,
}

impl Default for FinetuneConfig {
    fn default() -> Self {
        FinetuneConfig {
            episodes: 400,
            eval_every: 5,
            reset_optimizer: true,
            sync_targets: false,
            checkpoint_every: 100,
        }
    }
}

impl FinetuneConfig {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        check(self.episodes >= 1, "finetune.episodes", self.episodes, "must be at least 1")?;
        check(self.eval_every >= 1, "finetune.eval-every", self.eval_every, "must be at least 1")
    }
}

/// The learner fine-tuning starts from: `maddpg` with the optimizer and targets prepared as
/// `cfg` says, and an empty replay buffer. [`finetune_from`] trains it from
/// `TrainState::train(learner, seed)`.
pub fn finetune_learner(mut maddpg: Maddpg, schedule: &Schedule, cfg: &FinetuneConfig) -> Result<Learner> {
    cfg.validate()?;
    if cfg.reset_optimizer {
        maddpg.reset_optimizer();
    }
    if cfg.sync_targets {
        maddpg.sync_targets();
    }
    Learner::new(maddpg, schedule.clone())
}

/// The single-task training config of fine-tuning.
pub fn finetune_train_config(cfg: &FinetuneConfig) -> TrainConfig {
    TrainConfig { episodes: cfg.episodes, eval_every: cfg.eval_every, checkpoint_every: cfg.checkpoint_every }
}

/// Fine-tune `maddpg` on `task` and report a row at episode 0 and every `eval_every` episodes.
#[allow(clippy::too_many_arguments)]
pub fn finetune(
    maddpg: Maddpg,
    schedule: &Schedule,
    env: &mut Env,
    task: Task,
    cfg: &FinetuneConfig,
    eval: &EvalConfig,
    seed: u64,
    reporter: &mut dyn Reporter,
) -> Result<(Learner, EvalRow)> {
    let mut state = TrainState::train(finetune_learner(maddpg, schedule, cfg)?, seed);
    let last = finetune_from(&mut state, env, task, cfg, eval, reporter)?;
    let learner = state.slots.pop().map(|s| s.learner).expect("one learner");
    Ok((learner, last))
}

/// Continue fine-tuning from `state` (see [`crate::train_from`]).
pub fn finetune_from(
    state: &mut TrainState,
    env: &mut Env,
    task: Task,
    cfg: &FinetuneConfig,
    eval: &EvalConfig,
    reporter: &mut dyn Reporter,
) -> Result<EvalRow> {
    cfg.validate()?;
    train_from(state, env, &[task], &[task], &finetune_train_config(cfg), eval, reporter)
}
