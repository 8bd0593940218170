//! Errors of the env crate: every message names the parameter, the bad value and what is allowed.

/// What can be wrong with an env or task description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// A parameter outside its allowed range.
    #[error("{name} = {value}: {allowed}")]
    OutOfRange {
        /// The parameter (config key or argument) at fault.
        name: String,
        /// The value given, as text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A task order that is not a permutation of the agents.
    #[error("order {order:?} is not a permutation of 0..{n}")]
    NotAPermutation {
        /// The order given.
        order: Vec<usize>,
        /// The number of agents.
        n: usize,
    },
}

impl EnvError {
    pub(crate) fn range(name: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        EnvError::OutOfRange { name: name.to_string(), value: value.to_string(), allowed: allowed.into() }
    }
}
