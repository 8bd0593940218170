//! chrono-run: the lifecycle of a run. A run directory ([`dir`]) claimed by its lock, its
//! resolved config ([`config`]), its learning curve (in the schema `chrono report` reads), its
//! reference runs and the policies they name ([`policies`]), its saved states, and the one
//! driver ([`driver`]) that runs a protocol to its end, to a signal ([`signals`]) or to a
//! numeric fault, for training ([`training`]) and fine-tuning ([`finetuning`]) alike, with
//! either learner (MADDPG and MAPPO through chrono-meta's protocols); and above runs, the
//! experiment ([`plan`]: the protocol's runs, shards of a cluster array; [`experiment`]: its
//! child processes). The binary keeps clap, loading the config and exit codes. Only what the
//! binary calls is public; the modules of a run's files, states and learners are the crate's.
mod checkpoints;
mod children;
pub mod config;
mod csv_log;
mod digest;
pub mod dir;
pub mod driver;
pub mod error;
pub mod experiment;
pub mod finetuning;
mod lock;
mod mappo_pretrain;
mod mappo_pretrain_state;
mod mappo_state;
mod mappo_train;
pub mod orders;
pub mod plan;
pub mod policies;
mod references;
pub mod report;
pub mod signals;
mod state;
pub mod trace;
pub mod training;

pub use config::{ConfigError, Flag, Resolved};
pub use error::{Error, Result, Usage};
