//! The run crate's errors: a [`Error::Usage`] is the user's to fix (a flag, a config value, a
//! file they named, a run directory another process holds) and the binary exits 2 for it;
//! everything else is I/O or an internal fault (exit 1).
use std::fmt::Display;

/// An error of the run lifecycle.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config that does not parse or validate.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// Bad input the user can fix; the message names the flag, key or file.
    #[error("{0}")]
    Usage(String),
    /// A failed operation on the named file or part (an OS error, a library error), with its
    /// cause.
    #[error("{what}: {source}")]
    Context {
        /// The file and the operation, e.g. `runs/x/train.csv: write`.
        what: String,
        /// The cause.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// A fault that is not the user's input (a corrupt saved state, a replay that did not
    /// reach its unit); the message is complete.
    #[error("{0}")]
    Fault(String),
    /// The world.
    #[error(transparent)]
    Env(#[from] chrono_env::EnvError),
    /// The learner.
    #[error(transparent)]
    Maddpg(#[from] chrono_maddpg::Error),
    /// The protocols.
    #[error(transparent)]
    Meta(#[from] chrono_meta::Error),
    /// The MAPPO learner.
    #[error(transparent)]
    Mappo(#[from] chrono_mappo::Error),
    /// Reading run CSVs, tables and figures.
    #[error(transparent)]
    Report(#[from] chrono_report::Error),
    /// A signal asked to stop while nothing could be saved yet (a wait for a FIFO's reader):
    /// the binary exits with the signal's code.
    #[error("{message}")]
    Stopped {
        /// SIGINT or SIGTERM.
        signal: i32,
        /// What was stopped, complete.
        message: String,
    },
}

/// A result of the run crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Whether the user can fix this by changing the input (exit code 2).
    pub fn is_usage(&self) -> bool {
        match self {
            Error::Usage(_) | Error::Config(_) => true,
            Error::Context { source, .. } => source.downcast_ref::<Error>().is_some_and(Error::is_usage),
            _ => false,
        }
    }

    /// Whether training met a NaN or an infinity (a loss, a weight, an evaluation return):
    /// the driver then rebuilds the state of the last finite unit.
    pub fn is_non_finite(&self) -> bool {
        matches!(
            self,
            Error::Meta(chrono_meta::Error::NonFinite { .. }) | Error::Mappo(chrono_mappo::Error::NonFinite { .. })
        )
    }
}

/// An argument or config value that is not allowed; the message names it and what is allowed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Usage(pub String);

impl Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

impl From<Usage> for Error {
    fn from(u: Usage) -> Self {
        Error::Usage(u.0)
    }
}

/// A fault with a formatted message: `fault!("{}: no state", dir.display())`.
#[macro_export]
macro_rules! fault {
    ($($t:tt)*) => { $crate::Error::Fault(format!($($t)*)) };
}

/// What went wrong where, attached to an I/O result or a missing value.
pub trait Context<T> {
    /// The error with `what` (the file and operation) in front.
    fn with_context<S: Display>(self, what: impl FnOnce() -> S) -> Result<T>;
    /// [`Context::with_context`] with a fixed text.
    fn context<S: Display>(self, what: S) -> Result<T>
    where
        Self: Sized,
    {
        self.with_context(|| what)
    }
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for std::result::Result<T, E> {
    fn with_context<S: Display>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|source| Error::Context { what: what().to_string(), source: Box::new(source) })
    }
}

impl<T> Context<T> for Option<T> {
    fn with_context<S: Display>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.ok_or_else(|| Error::Fault(what().to_string()))
    }
}

/// chrono-files' error about the output `what` names (`--out`, `run directory`): a refused
/// path is the user's to change, a failed write is I/O, a wait ended by a signal is a stop.
pub fn output_error(what: &str, e: chrono_files::Error) -> Error {
    match e {
        e @ chrono_files::Error::Refused { .. } => Error::Usage(format!("{what} {e}")),
        chrono_files::Error::Stopped { path, signal } => Error::Stopped {
            signal,
            message: format!(
                "{what} {}: stopped by {} while waiting for a reader",
                path.display(),
                crate::signals::name(signal)
            ),
        },
        e => Error::Fault(format!("{what} {e}")),
    }
}

/// Write `bytes` to `path` as one output (whole or not at all; see chrono-files).
pub fn write_output(path: &std::path::Path, bytes: &[u8], what: &str) -> Result<()> {
    chrono_files::write(path, bytes).map_err(|e| output_error(what, e))
}

/// Write `bytes` to `path`, a file of a directory chrono owns (`what`: `run directory`,
/// `experiment directory`): whole or not at all, and never through a link or onto a special
/// file ([`chrono_files::classify_owned`]).
pub fn write_owned(path: &std::path::Path, bytes: &[u8], what: &str) -> Result<()> {
    chrono_files::write_owned(path, bytes).map_err(|e| output_error(what, e))
}

/// Check, before the first byte of a run is written, that `path` in a directory chrono owns
/// can be written as its own file (nothing there, or a regular file that is not a link).
pub(crate) fn check_owned(path: &std::path::Path, what: &str) -> Result<()> {
    chrono_files::classify_owned(path).map(|_| ()).map_err(|e| output_error(what, e))
}

/// A checkpoint the user named with `flag` (`--checkpoint`, `--policy`) that does not load: a
/// wrong, corrupt or non-finite file is theirs to replace (a usage error); a failed read is I/O.
/// The library's message already names the file ("checkpoint PATH: ..."): the flag replaces
/// the word instead of repeating the path.
pub(crate) fn checkpoint_error(flag: &str, e: chrono_maddpg::Error) -> Error {
    let msg = e.to_string();
    let msg = match msg.strip_prefix("checkpoint ") {
        Some(rest) => format!("{flag} {rest}"),
        None => format!("{flag}: {msg}"),
    };
    match e {
        chrono_maddpg::Error::CheckpointIo { .. }
        | chrono_maddpg::Error::Candle(_)
        | chrono_maddpg::Error::Nn(chrono_nn::Error::Candle(_)) => Error::Fault(msg),
        _ => Error::Usage(msg),
    }
}
