//! The binary's side of `chrono-files` (outputs whole or untouched, temp files removed on every
//! error path, non-regular outputs written through or refused): its errors as `chrono` reports
//! them. A refused path is the user's to change (exit 2); a failed write is I/O (exit 1).
use std::path::Path;

use anyhow::Result;
pub use chrono_files::OutputFile;

use crate::usage::Usage;

/// `e`, prefixed with what the file is (`--out`, `run directory`).
pub fn error(what: &str, e: chrono_files::Error) -> anyhow::Error {
    match e {
        e @ chrono_files::Error::Refused { .. } => Usage(format!("{what} {e}")).into(),
        e => anyhow::anyhow!("{what} {e}"),
    }
}

/// Start writing the output `path` (named `what` in errors, e.g. "--out").
pub fn create(path: &Path, what: &str) -> Result<OutputFile> {
    OutputFile::create(path).map_err(|e| error(what, e))
}

/// Finish writing `f` (see [`OutputFile::commit`]).
pub fn commit(f: OutputFile, what: &str) -> Result<()> {
    f.commit().map_err(|e| error(what, e))
}

/// Write `bytes` to `path` as one output.
pub fn write(path: &Path, bytes: &[u8], what: &str) -> Result<()> {
    chrono_files::write(path, bytes).map_err(|e| error(what, e))
}
