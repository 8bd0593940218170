//! Files appear whole or not at all: write a temp file in the same folder, fsync, rename.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// A file being written; it replaces `path` only on [`AtomicFile::commit`]. Dropped without a
/// commit, the temp file is removed and `path` is untouched.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Start writing `path` (named `what` in errors, e.g. "--out").
    pub fn create(path: &Path, what: &str) -> Result<Self> {
        let name = path.file_name().with_context(|| format!("{what} {}: not a file name", path.display()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp{}", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        let f = File::create(&tmp).with_context(|| format!("{what} {}: cannot create", path.display()))?;
        Ok(AtomicFile { path: path.to_path_buf(), tmp, out: Some(BufWriter::new(f)) })
    }

    /// The writer.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.out.as_mut().expect("not committed")
    }

    /// Flush, fsync and move into place.
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("not committed");
        let f =
            out.into_inner().map_err(|e| e.into_error()).with_context(|| format!("{}: write", self.path.display()))?;
        f.sync_all().with_context(|| format!("{}: fsync", self.path.display()))?;
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("{}: rename", self.path.display()))?;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically.
pub fn write(path: &Path, bytes: &[u8], what: &str) -> Result<()> {
    let mut f = AtomicFile::create(path, what)?;
    f.writer().write_all(bytes).with_context(|| format!("{}: write", path.display()))?;
    f.commit()
}
