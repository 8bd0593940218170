//! MADDPG (Lowe et al. 2017; paper section 3.3.1, eq. 8-10) on candle: per-agent actors,
//! centralized critics, soft-updated targets, a shared replay buffer, checkpoints, and a fast
//! plain-f32 acting path. See `docs/maddpg-notes.md` for measurements and design choices.
//!
//! Determinism contract: with one thread (`RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1`), the same
//! seed, config and sequence of calls give bit-identical weights, updates and actions on the
//! same machine. All randomness comes from `ChaCha8Rng` arguments; candle's RNG is never used.

mod actor_grad;
pub mod adam;
pub mod checkpoint;
pub mod config;
mod critic_grad;
pub mod error;
mod kernels;
pub mod maddpg;
mod mlp;
#[cfg(test)]
mod naive_reference;
pub mod noise;
pub mod params;
pub mod prior;
pub mod replay;
pub mod snapshot;
pub mod targets;
pub mod update;

pub use adam::AdamState;
pub use checkpoint::{read_dims, Checkpoint};
pub use config::{ActorOutputInit, MaddpgConfig};
pub use error::{Error, Result};
pub use maddpg::Maddpg;
pub use noise::{add_gaussian_noise, NoiseConfig};
pub use params::{ParamLayout, ParamSpec};
pub use prior::ActorPrior;
pub use replay::{Batch, ReplayBuffer, ACT_DIM, REPLAY_MAGIC};
pub use snapshot::ActorSnapshot;
pub use targets::soft_update;
pub use update::UpdateStats;
