//! The error type of the statistics: which statistic, and what about its input it cannot take.

/// A statistic that cannot be computed for the input given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A statistic was asked of too few values (e.g. a standard deviation of one value).
    #[error("{what} needs at least {needed} values, got {got}")]
    TooFew {
        /// The statistic.
        what: &'static str,
        /// Minimum count.
        needed: usize,
        /// Count given.
        got: usize,
    },
    /// A value outside its domain (a probability outside (0, 1), df <= 0, NaN in a sample, ...).
    #[error("{what} = {value}: {expected}")]
    Domain {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: String,
    },
    /// A statistic that is undefined for this sample (e.g. Welch's t when both samples are constant).
    #[error("{0}")]
    Undefined(String),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn domain(what: &'static str, value: impl ToString, expected: impl Into<String>) -> Error {
    Error::Domain { what, value: value.to_string(), expected: expected.into() }
}

/// `xs` holds only finite values.
pub(crate) fn check_finite(what: &'static str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(domain(what, xs[i], format!("value {i} of the sample is not finite"))),
        None => Ok(()),
    }
}

/// `xs` holds at least `needed` values, all finite.
pub(crate) fn check_len(what: &'static str, xs: &[f64], needed: usize) -> Result<()> {
    if xs.len() < needed {
        return Err(Error::TooFew { what, needed, got: xs.len() });
    }
    check_finite(what, xs)
}
