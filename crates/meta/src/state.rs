//! The whole state of a training run between two units (episodes, or epochs of pre-training):
//! everything [`crate::train_from`] and [`crate::pretrain_from`] need to continue exactly as if
//! they had never stopped. A [`crate::Units`] reporter is handed it after every unit; its saved form
//! (named byte blobs and a manifest, no files) is in [`crate::saved`].

use chrono_maddpg::Maddpg;
use rand_chacha::ChaCha8Rng;

use crate::gate::GateState;
use crate::learner::Learner;
use crate::streams::Rngs;

/// One learner with the streams it trains from.
#[derive(Debug, Clone)]
pub struct Slot {
    /// Networks, Adam state, replay buffer, counters.
    pub learner: Learner,
    /// Env-reset, noise and replay streams.
    pub rngs: Rngs,
}

/// Counters at the start of a training call, so rows count from there (a fine-tuned checkpoint
/// arrives with its pre-training updates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Base {
    /// Gradient updates of the learner at the start.
    pub updates: u64,
    /// Env steps of the learner at the start.
    pub env_steps: u64,
    /// Episodes of the learner at the start.
    pub episodes: u64,
}

/// Single-task training or fine-tuning (also training on several tasks, one drawn per
/// episode): one learner, counted from where it started.
#[derive(Debug, Clone)]
pub struct SingleTask {
    /// The learner and its streams.
    pub slot: Slot,
    /// The learner's counters when training started.
    pub base: Base,
    /// Evaluation-gated fine-tuning's incumbent and progress ([`crate::gate`]); `None` when
    /// the run is not gated.
    pub gate: Option<GateState>,
}

/// Pre-training (META or DR): its learners and theta, the networks it produces.
#[derive(Debug, Clone)]
pub struct Pretraining {
    /// One learner per training task (META: each keeps its replay buffer, and per the config
    /// its targets and Adam state, across epochs), or DR's one.
    pub slots: Vec<Slot>,
    /// theta (META) or a copy of the DR learner's networks.
    pub theta: Maddpg,
}

/// What a training state is: which of the protocols it continues.
// One per run, held by value and never in a collection: boxing the larger variant would only
// add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Shape {
    /// [`crate::train_from`], [`crate::finetune_from`].
    SingleTask(SingleTask),
    /// [`crate::pretrain_from`].
    Pretraining(Pretraining),
}

/// Everything that changes while a run trains.
#[derive(Debug, Clone)]
pub struct TrainState {
    /// Units completed: episodes (single-task training, fine-tuning) or epochs (pre-training).
    pub done: u64,
    /// The task-sampling stream (DR and META epochs, multi-task training).
    pub tasks: ChaCha8Rng,
    /// Wall-clock seconds spent training so far, over every session of the run.
    pub wall_s: f64,
    /// The learners, and what the protocol keeps beside them.
    pub shape: Shape,
}

impl TrainState {
    /// The learners: one for single-task training and DR, one per training task for META.
    pub fn slots(&self) -> &[Slot] {
        match &self.shape {
            Shape::SingleTask(s) => std::slice::from_ref(&s.slot),
            Shape::Pretraining(p) => &p.slots,
        }
    }

    /// Env steps of all learners.
    pub fn env_steps(&self) -> u64 {
        self.slots().iter().map(|s| s.learner.env_steps).sum()
    }

    /// The networks the run produces (its checkpoint): theta when pre-training, else the
    /// learner's.
    pub fn trained(&self) -> &Maddpg {
        match &self.shape {
            Shape::SingleTask(s) => &s.slot.learner.maddpg,
            Shape::Pretraining(p) => &p.theta,
        }
    }

    /// The state's one learner and what single-task training keeps beside it, or an error
    /// naming what `protocol` was handed (a pre-training state).
    pub(crate) fn single_task(&mut self, protocol: &str) -> crate::Result<&mut SingleTask> {
        match &mut self.shape {
            Shape::SingleTask(s) => Ok(s),
            Shape::Pretraining(p) => Err(crate::Error::Report(format!(
                "{protocol} continues a single-task state, this one is a pre-training state ({} learners and theta)",
                p.slots.len()
            ))),
        }
    }

    /// Pre-training's learners and theta, or an error naming what `protocol` was handed.
    pub(crate) fn pretraining(&mut self, protocol: &str) -> crate::Result<&mut Pretraining> {
        match &mut self.shape {
            Shape::Pretraining(p) => Ok(p),
            Shape::SingleTask(_) => Err(crate::Error::Report(format!(
                "{protocol} continues a pre-training state, this one is a single-task state"
            ))),
        }
    }
}
