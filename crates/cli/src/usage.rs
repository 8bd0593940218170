//! A bad argument: the binary exits with code 2 (usage) for these.

pub use chrono_run::Usage;

/// A library's range error, read from its typed fields: the key at fault, the value given
/// and what is allowed.
pub trait RangeError: std::fmt::Display {
    /// `(key, value, allowed)`, or `None` for an error of another kind.
    fn parts(&self) -> Option<(&str, &str, &str)>;
}

impl RangeError for chrono_env::EnvError {
    fn parts(&self) -> Option<(&str, &str, &str)> {
        match self {
            chrono_env::EnvError::OutOfRange { name, value, allowed } => Some((name, value, allowed)),
            _ => None,
        }
    }
}

impl RangeError for chrono_meta::Error {
    fn parts(&self) -> Option<(&str, &str, &str)> {
        match self {
            chrono_meta::Error::InvalidConfig { field, value, expected } => Some((field, value, expected)),
            _ => None,
        }
    }
}

/// A library range error about the value of flag `--arg`: a usage error naming the flag.
pub fn arg_error(arg: &str, e: impl RangeError) -> anyhow::Error {
    let msg = match e.parts() {
        Some((_, value, allowed)) => format!("--{arg} {value}: {allowed}"),
        None => format!("--{arg}: {e}"),
    };
    Usage(msg).into()
}
