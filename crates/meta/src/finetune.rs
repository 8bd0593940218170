//! Meta-testing: fine-tune a pre-trained (or random) MADDPG on one unseen task, evaluating on that
//! task every few episodes. It is single-task training ([`crate::train`]) started from the
//! pre-trained weights with a fresh replay buffer. `[finetune]` may also give the learner its
//! own learning rates, learning-rate decay, noise, warm-up and learned reward for fine-tuning
//! only: the pre-training values move a converged policy too far
//! (docs/experiments/which-finetuning-settings-adapt.md).
//!
//! Two fine-tunings are named here. [`FinetuneConfig::default`] is chrono's: slow actors, fast
//! critics on the team reward, and an evaluation gate that keeps a policy only when it plays at
//! least as well as the last one kept, chosen on a validation order of the training split
//! (docs/RESULTS.md, "The default fine-tuning of `chrono eval`"). [`FinetuneConfig::paper`] is the
//! paper's (section 4.3): the pre-training learner unchanged, no gate.

use chrono_env::{Env, Task};
use chrono_maddpg::{Maddpg, MaddpgConfig};
use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::evaluate::EvalConfig;
use crate::gate::GateConfig;
use crate::learner::{LearnReward, Learner, Schedule};
use crate::reporter::{EvalRow, Units};
use crate::state::{Shape, TrainState};
use crate::train::{train_from, TrainConfig};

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
    /// Fine-tuning only: the actors' learning rate (unset: `maddpg.actor-lr`). Default
    /// [`DEFAULT_ACTOR_LR`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actor_lr: Option<f64>,
    /// Fine-tuning only: the critics' learning rate (unset: `maddpg.critic-lr`). Default
    /// [`DEFAULT_CRITIC_LR`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critic_lr: Option<f64>,
    /// Fine-tuning only: `schedule.lr-decay`, env steps of linear learning-rate decay.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr_decay: Option<u64>,
    /// Fine-tuning only: `schedule.lr-end`, the factor on the rates at the end of the decay.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr_end: Option<f64>,
    /// Fine-tuning only: a constant exploration noise standard deviation, in action units
    /// (else `[maddpg.noise]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_std: Option<f64>,
    /// Fine-tuning only: `schedule.warmup`, transitions before the first update.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warmup: Option<usize>,
    /// Fine-tuning only: `schedule.actor-delay`, env steps of critic-only warm-up.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actor_delay: Option<u64>,
    /// Fine-tuning only: `schedule.reward`, what the critics learn (`own` or `team`). Default
    /// `team`: the return the evaluation scores.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reward: Option<LearnReward>,
    /// Evaluation-gated updates ([`crate::gate`]): training episodes between two gates, 0 = no
    /// gate. Default [`DEFAULT_GATE_EVERY`]. A gate's comparison episodes count in `episodes`.
    pub gate_every: u64,
    /// Episodes each of the two policies plays per gate (on the same resets). Default 5.
    pub gate_episodes: u64,
}

/// The actors' fine-tuning learning rate of chrono's fine-tuning (Adam): 1,000x slower than
/// pre-training's 1e-2, so the pre-trained policy moves only where the gate confirms it helps.
/// Chosen on validation order 3 (docs/RESULTS.md).
pub const DEFAULT_ACTOR_LR: f64 = 1e-5;
/// The critics' fine-tuning learning rate (Adam): faster than the actors' by orders of magnitude,
/// the two-timescale condition (docs/experiments/which-finetuning-settings-adapt.md).
pub const DEFAULT_CRITIC_LR: f64 = 3e-3;
/// Training episodes between two evaluation gates (docs/experiments/
/// can-a-pd-or-scripted-prior-help-finetuning.md: 40 with 5 + 5 comparison episodes kept the most
/// of META's gain per comparison episode on the validation order).
pub const DEFAULT_GATE_EVERY: u64 = 40;

impl Default for FinetuneConfig {
    /// chrono's fine-tuning (see the module documentation).
    fn default() -> Self {
        FinetuneConfig {
            actor_lr: Some(DEFAULT_ACTOR_LR),
            critic_lr: Some(DEFAULT_CRITIC_LR),
            reward: Some(LearnReward::Team),
            gate_every: DEFAULT_GATE_EVERY,
            ..FinetuneConfig::paper()
        }
    }
}

impl FinetuneConfig {
    /// The paper's fine-tuning (section 4.3): 400 episodes, an evaluation every 5, the
    /// pre-training learner's rates and reward, no gate.
    pub fn paper() -> Self {
        FinetuneConfig {
            episodes: 400,
            eval_every: 5,
            reset_optimizer: true,
            sync_targets: false,
            checkpoint_every: 100,
            actor_lr: None,
            critic_lr: None,
            lr_decay: None,
            lr_end: None,
            noise_std: None,
            warmup: None,
            actor_delay: None,
            reward: None,
            gate_every: 0,
            gate_episodes: GateConfig::default().episodes,
        }
    }

    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        check(self.episodes >= 1, "finetune.episodes", self.episodes, "must be at least 1")?;
        check(self.eval_every >= 1, "finetune.eval-every", self.eval_every, "must be at least 1")?;
        let pos = |v: Option<f64>| v.is_none_or(|x| x.is_finite() && x > 0.0);
        check(pos(self.actor_lr), "finetune.actor-lr", show(self.actor_lr), "must be finite and > 0")?;
        check(pos(self.critic_lr), "finetune.critic-lr", show(self.critic_lr), "must be finite and > 0")?;
        let unit = self.lr_end.is_none_or(|x| (0.0..=1.0).contains(&x));
        check(unit, "finetune.lr-end", show(self.lr_end), "must be between 0 and 1")?;
        let noise = self.noise_std.is_none_or(|x| x.is_finite() && x >= 0.0);
        check(noise, "finetune.noise-std", show(self.noise_std), "must be finite and >= 0")?;
        check(self.warmup != Some(0), "finetune.warmup", 0, "must be at least 1")?;
        self.gate().validate()
    }

    /// The gate of [`crate::gate`] this table asks for.
    pub fn gate(&self) -> GateConfig {
        GateConfig { every: self.gate_every, episodes: self.gate_episodes }
    }

    /// The learner's config and schedule for fine-tuning: `maddpg` and `schedule` with this
    /// table's fine-tuning-only values put in. Applying it twice gives the same result.
    pub fn apply(&self, maddpg: &mut MaddpgConfig, schedule: &mut Schedule) {
        if let Some(v) = self.actor_lr {
            maddpg.actor_lr = v;
        }
        if let Some(v) = self.critic_lr {
            maddpg.critic_lr = v;
        }
        if let Some(v) = self.noise_std {
            maddpg.noise.std_start = v;
            maddpg.noise.std_end = v;
            maddpg.noise.decay_steps = 0;
        }
        if let Some(v) = self.lr_decay {
            schedule.lr_decay = v;
        }
        if let Some(v) = self.lr_end {
            schedule.lr_end = v;
        }
        if let Some(v) = self.warmup {
            schedule.warmup = v;
        }
        if let Some(v) = self.actor_delay {
            schedule.actor_delay = v;
        }
        if let Some(v) = self.reward {
            schedule.reward = v;
        }
    }
}

fn show<T: ToString>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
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
    TrainConfig {
        episodes: cfg.episodes,
        eval_every: cfg.eval_every,
        checkpoint_every: cfg.checkpoint_every,
        gate: cfg.gate(),
    }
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
    reporter: &mut dyn Units<TrainState>,
) -> Result<(Learner, EvalRow)> {
    let mut state = TrainState::train(finetune_learner(maddpg, schedule, cfg)?, seed);
    let last = finetune_from(&mut state, env, task, cfg, eval, reporter)?;
    match state.shape {
        Shape::SingleTask(s) => Ok((s.slot.learner, last)),
        Shape::Pretraining(_) => Err(Error::Report("fine-tuning ended with a pre-training state".into())),
    }
}

/// Continue fine-tuning from `state` (see [`crate::train_from`]).
pub fn finetune_from(
    state: &mut TrainState,
    env: &mut Env,
    task: Task,
    cfg: &FinetuneConfig,
    eval: &EvalConfig,
    reporter: &mut dyn Units<TrainState>,
) -> Result<EvalRow> {
    cfg.validate()?;
    train_from(state, env, &[task], &[task], &finetune_train_config(cfg), eval, reporter)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_apply_only_what_is_set_and_are_idempotent() {
        let cfg = FinetuneConfig {
            actor_lr: Some(1e-4),
            lr_decay: Some(10_000),
            noise_std: Some(0.05),
            reward: Some(LearnReward::Team),
            ..FinetuneConfig::paper()
        };
        cfg.validate().unwrap();
        let (mut m, mut s) = (MaddpgConfig::default(), Schedule::default());
        cfg.apply(&mut m, &mut s);
        assert_eq!((m.actor_lr, m.critic_lr), (1e-4, MaddpgConfig::default().critic_lr));
        assert_eq!((m.noise.std_start, m.noise.std_end, m.noise.decay_steps), (0.05, 0.05, 0));
        assert_eq!((s.lr_decay, s.lr_end, s.warmup), (10_000, 0.0, Schedule::default().warmup));
        assert_eq!(s.reward, LearnReward::Team);
        let (m1, s1) = (m.clone(), s.clone());
        cfg.apply(&mut m, &mut s);
        assert_eq!((m, s), (m1, s1));
        let (mut m, mut s) = (MaddpgConfig::default(), Schedule::default());
        FinetuneConfig::paper().apply(&mut m, &mut s);
        assert_eq!((m, s), (MaddpgConfig::default(), Schedule::default()), "no overrides, no change");
        let (mut m, mut s) = (MaddpgConfig::default(), Schedule::default());
        FinetuneConfig::default().apply(&mut m, &mut s);
        assert_eq!((m.actor_lr, m.critic_lr, s.reward), (DEFAULT_ACTOR_LR, DEFAULT_CRITIC_LR, LearnReward::Team));
        assert_eq!(FinetuneConfig::default().gate().every, DEFAULT_GATE_EVERY);
    }

    #[test]
    fn bad_overrides_name_their_key() {
        for (cfg, key) in [
            (FinetuneConfig { actor_lr: Some(0.0), ..Default::default() }, "finetune.actor-lr"),
            (FinetuneConfig { critic_lr: Some(f64::NAN), ..Default::default() }, "finetune.critic-lr"),
            (FinetuneConfig { lr_end: Some(2.0), ..Default::default() }, "finetune.lr-end"),
            (FinetuneConfig { noise_std: Some(-1.0), ..Default::default() }, "finetune.noise-std"),
            (FinetuneConfig { warmup: Some(0), ..Default::default() }, "finetune.warmup"),
        ] {
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
    }
}
