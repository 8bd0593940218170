//! chrono-meta: the training protocols, written once for every learner ([`protocol`]):
//! single-task training, domain randomization, Reptile meta-training and fine-tuning,
//! evaluation on fixed episodes and the statistics of their results; with MADDPG's side of
//! them (its [`Learner`], states and evaluation gate).
pub mod error;
pub mod evaluate;
pub mod finetune;
pub mod gate;
pub mod learner;
pub mod pretrain;
pub mod protocol;
pub mod reporter;
pub mod reptile;
pub mod saved;
pub mod state;
pub mod stats;
pub mod streams;
pub mod train;

pub use error::{Error, Result};
pub use evaluate::{evaluate, evaluate_returns, evaluate_returns_until, evaluate_until, EvalConfig};
pub use finetune::{finetune, finetune_from, finetune_learner, finetune_train_config, FinetuneConfig};
pub use gate::{GateConfig, GateProgress, GateState};
pub use learner::{LearnReward, Learner, Schedule};
pub use pretrain::{pretrain, pretrain_from, Pretrained};
pub use protocol::{
    run_epochs, run_inner_loops, run_units, sample_tasks, EpochLearner, InnerLoop, Method, OptimizerMode,
    PretrainConfig, TargetMode, UnitLearner,
};
pub use reporter::{report_unit, EvalRow, Units};
pub use reptile::{meta_step, EpsSchedule, Form};
pub use saved::{SavedState, StateManifest, StateSpec};
pub use state::{Base, Pretraining, Shape, SingleTask, Slot, TrainState};
pub use stats::{summarize, Summary};
pub use streams::{stream, RngPos, Rngs, Stream};
pub use train::{train, train_from, TrainConfig};
