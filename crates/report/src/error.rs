//! The error type of the reporting library.
//!
//! Every variant names what a user has to fix: the file and line of a bad CSV field, the method and
//! step missing from a table, the statistic that is undefined for the sample given.

use std::path::PathBuf;

/// Everything that can stop a report, a table or a figure.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A run CSV (or references CSV) could not be opened or read.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said (in the message, not a `source`, so a printed chain says it once).
        cause: std::io::Error,
    },
    /// A figure or table could not be written (the path is refused, or a write failed).
    #[error("{0}")]
    Write(chrono_files::Error),
    /// The CSV was malformed (unbalanced quotes, ragged rows, bad UTF-8).
    #[error("{}: line {line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What the CSV reader said.
        message: String,
    },
    /// The header is not the one runs write.
    #[error("{}: bad header `{found}`, expected `{expected}`", path.display())]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// The header found (comma-joined).
        found: String,
        /// The header expected.
        expected: String,
    },
    /// A field that must be a number is not one (or is NaN / infinite).
    #[error("{}: line {line}: column `{column}` = `{value}` is not a finite number", path.display())]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: String,
        /// The text found.
        value: String,
    },
    /// A CSV with a header and no rows.
    #[error("{}: no data rows", path.display())]
    EmptyCurve {
        /// The file.
        path: PathBuf,
    },
    /// Two seeds of one method were evaluated at different points, so they cannot be averaged.
    #[error("x grids differ: {} vs {}: {detail}", first.display(), other.display())]
    GridMismatch {
        /// The first curve (the reference grid).
        first: PathBuf,
        /// The curve that differs.
        other: PathBuf,
        /// Where they differ.
        detail: String,
    },
    /// A statistic that cannot be computed for the sample given (too few values, a value outside
    /// its domain, a constant sample where a variance must be positive).
    #[error(transparent)]
    Stats(#[from] chrono_stats::Error),
    /// Seeds to average into a band, and none given.
    #[error("curve aggregation needs at least one seed's curve, got none")]
    NoCurves,
    /// A table spec with no fine-tuning steps to tabulate.
    #[error("table steps = []: at least one step")]
    NoSteps,
    /// A table asked for a fine-tuning step that a method's curves do not contain.
    #[error("method {method}: no evaluation at {step} env steps (grid: {grid})")]
    MissingStep {
        /// The method.
        method: String,
        /// The step asked for.
        step: u64,
        /// A short description of the grid that was there.
        grid: String,
    },
    /// A method has no seeds.
    #[error("method {0}: no runs")]
    NoRuns(String),
    /// Drawing or encoding a figure failed.
    #[error("{}: {message}", path.display())]
    Plot {
        /// The output file.
        path: PathBuf,
        /// What plotters or the encoder said.
        message: String,
    },
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;

impl From<chrono_files::Error> for Error {
    fn from(e: chrono_files::Error) -> Self {
        Error::Write(e)
    }
}
