//! MAPPO (Yu et al. 2021) on chrono's batched world: one Gaussian actor shared by all agents,
//! told apart by a one-hot agent index; a centralized value on the joint observation with one
//! head per agent; GAE(lambda); the clipped surrogate, MAPPO's clipped value loss and an
//! entropy bonus; advantage normalization; minibatch epochs; global gradient-norm clipping;
//! linear learning-rate annealing. Rollouts come from many worlds at once through
//! chrono-env's batched rollout loop; the networks, fused kernels and Adam are chrono-nn's, the
//! same code chrono-maddpg trains with, on candle.
//!
//! Determinism contract: with one thread, the same seed, config and sequence of calls give
//! bit-identical weights on the same machine and CPU kernel path (`chrono_nn::KernelPath`). Every
//! random draw comes from a `ChaCha8Rng` argument: weights from `init`'s, actions from
//! `iterate`'s policy stream, minibatch order from its minibatch stream, resets from the env's
//! own per-world streams.
//!
//! Two normalizations are built, both off by default (so a default run keeps the bits it had
//! before them): `mappo.obs-norm`, running statistics of every observation feature applied to
//! the actor's and the value's inputs, and `mappo.value-norm`, the value predicting returns
//! scaled by their running statistics (optionally PopArt's output-preserving rescale). Their
//! statistics ([`normalize`]) are part of the learner's bytes.

pub mod actor;
pub mod config;
mod deal;
pub mod error;
pub mod evaluate;
pub mod gae;
pub mod layout;
pub mod learner;
pub mod losses;
pub mod normalize;
pub mod rollout;
pub mod state;

pub use actor::GaussianActor;
pub use config::{MappoConfig, RewardMode, ValueNorm};
pub use error::{Error, Result};
pub use evaluate::evaluate_batched;
pub use learner::{IterStats, Mappo};
pub use rollout::RolloutBuffer;
