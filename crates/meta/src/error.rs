//! The error type of the training protocols.

/// Everything that can stop a training or evaluation run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the learner (config, shapes, checkpoints).
    #[error(transparent)]
    Maddpg(#[from] chrono_maddpg::Error),
    /// From the env (scenario parameters, tasks).
    #[error(transparent)]
    Env(#[from] chrono_env::EnvError),
    /// A configuration value outside its range, e.g. `meta.tasks-per-epoch = 0: must be ...`.
    #[error("{field} = {value}: {expected}")]
    InvalidConfig {
        /// Dotted key.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// A NaN or infinity in a loss, weight, action, observation or reward.
    #[error("non-finite {what} at {place}")]
    NonFinite {
        /// What was not finite (e.g. "critic loss of agent 1").
        what: String,
        /// Where: episode / epoch, env step.
        place: String,
    },
    /// A summary of evaluation returns that cannot be taken (no episodes, a non-finite return).
    #[error("evaluation: {0}")]
    Stats(#[from] chrono_stats::Error),
    /// A part of a saved state (a blob's name, or a manifest key) is missing or does not
    /// restore: `learner-0.safetensors: missing from the saved state`.
    #[error("{part}: {reason}")]
    SavedState {
        /// The blob or key.
        part: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The reporter (CSV writer, progress, stop flag) failed.
    #[error("{0}")]
    Report(String),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn check(ok: bool, field: &'static str, value: impl ToString, expected: impl Into<String>) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig { field, value: value.to_string(), expected: expected.into() })
    }
}
