//! Run directories: `runs/<name>__s<seed>__<UTC time>/` with the resolved config, the exact
//! command line, the chrono version and git commit, and the run's outputs.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};

use crate::atomic;
use crate::runlock::RunLock;
use crate::usage::Usage;

/// Default parent of run directories.
pub const RUNS: &str = "runs";
/// The reference policies' returns on a run's evaluation episodes, beside its CSV.
pub const REFERENCES: &str = "references.csv";

/// `YYYYmmddTHHMMSSZ` for a UNIX time (civil-from-days, H. Hinnant's algorithm).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// A seed for runs that do not name one (recorded in the run's config, so the run can be repeated).
pub fn fresh_seed() -> u64 {
    let t = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
    // splitmix64 of time and pid
    let mut z = t ^ ((std::process::id() as u64) << 32);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) % 1_000_000_000
}

/// A run directory this process writes: its path, and its lock ([`RunLock`]) for as long as
/// the value lives.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    _lock: RunLock,
}

impl std::ops::Deref for RunDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

/// Create and claim the run directory: `out` if given (it must not hold a run yet), else a new
/// one under `runs/`. The lock is taken before anything is written and the "holds a run" check
/// is made under it, so of two commands racing for one directory exactly one writes and the
/// other changes nothing. Writes `config.toml` and `command.txt` into it.
pub fn create(out: Option<&Path>, name: &str, seed: u64, config_toml: &str) -> Result<RunDir> {
    let dir = match out {
        Some(d) => d.to_path_buf(),
        None => {
            let now = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
            Path::new(RUNS).join(format!("{name}__s{seed}__{}", utc_stamp(now)))
        }
    };
    if std::fs::metadata(&dir).is_ok_and(|m| !m.is_dir()) {
        return Err(Usage(format!("--out {}: is a file, not a directory; name a new directory", dir.display())).into());
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("--out {}: cannot create", dir.display()))?;
    let lock = RunLock::acquire(&dir, "--out")?;
    if dir.join("config.toml").exists() {
        return Err(Usage(format!("--out {}: already holds a run; choose another directory", dir.display())).into());
    }
    let command: Vec<String> = std::env::args().collect();
    let info = format!(
        "command = {:?}\nversion = {:?}\ngit-commit = {:?}\n",
        command.join(" "),
        env!("CARGO_PKG_VERSION"),
        env!("CHRONO_GIT_COMMIT")
    );
    atomic::write(&dir.join("command.txt"), info.as_bytes(), "run directory")?;
    atomic::write(&dir.join("config.toml"), config_toml.as_bytes(), "run directory")?;
    Ok(RunDir { path: dir, _lock: lock })
}

/// Claim the run in `dir` to continue it (`--resume DIR`): its lock, before anything is read
/// or written, then the temp files a killed writer left (the lock says no writer is left).
pub fn claim(dir: &Path) -> Result<RunLock> {
    if !dir.is_dir() {
        return Err(Usage(format!("--resume {}: no such directory", dir.display())).into());
    }
    let lock = RunLock::acquire(dir, "--resume")?;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if chrono_files::is_temp_name(&e.file_name().to_string_lossy()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    Ok(lock)
}

/// The resolved config of the run in `dir` (`--resume DIR`), or a usage error when `dir` holds no run.
pub fn run_config(dir: &Path) -> Result<PathBuf> {
    let cfg = dir.join("config.toml");
    if !cfg.is_file() {
        return Err(Usage(format!("--resume {}: not a run directory (no config.toml)", dir.display())).into());
    }
    Ok(cfg)
}

/// True (after saying so) when the run in `dir` finished: its final checkpoint exists.
pub fn finished(dir: &Path) -> bool {
    let done = dir.join(crate::cmd_train::CHECKPOINT).is_file();
    if done {
        println!("{}: the run is finished ({} exists); nothing to resume", dir.display(), crate::cmd_train::CHECKPOINT);
    }
    done
}

/// A CSV file written row by row; each row goes out in one `write` and is flushed, so a kill
/// leaves whole rows only.
#[derive(Debug)]
pub struct CsvLog {
    file: File,
    path: PathBuf,
    rows: u64,
}

impl CsvLog {
    /// Create `path` with `header`.
    pub fn create(path: &Path, header: &str) -> Result<Self> {
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .with_context(|| format!("{}: cannot create", path.display()))?;
        file.write_all(format!("{header}\n").as_bytes()).with_context(|| format!("{}: write", path.display()))?;
        Ok(CsvLog { file, path: path.to_path_buf(), rows: 0 })
    }

    /// Reopen the CSV of a resumed run: check its header, keep its first `rows` data rows and
    /// drop what follows (rows written after the state being resumed, and a partial last line),
    /// then append from there. An error if it has fewer rows than that.
    pub fn resume(path: &Path, header: &str, rows: u64) -> Result<Self> {
        let text = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let mut ends = text.iter().enumerate().filter(|(_, &b)| b == b'\n').map(|(i, _)| i + 1);
        let head_end = ends.next().unwrap_or(0);
        if text[..head_end.saturating_sub(1)] != *header.as_bytes() {
            return Err(anyhow::anyhow!("{}: the header is not `{header}`", path.display()));
        }
        let mut keep = head_end;
        for k in 0..rows {
            keep = ends.next().with_context(|| {
                format!("{}: has {k} whole rows, the state being resumed recorded {rows}", path.display())
            })?;
        }
        let dropped = text[keep..].iter().filter(|&&b| b == b'\n').count();
        if keep < text.len() {
            eprintln!(
                "{}: dropping {dropped} row(s) written after the state ({} bytes)",
                path.display(),
                text.len() - keep
            );
        }
        let mut file =
            OpenOptions::new().write(true).open(path).with_context(|| format!("{}: cannot open", path.display()))?;
        file.set_len(keep as u64).with_context(|| format!("{}: truncate", path.display()))?;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
            .with_context(|| format!("{}: seek", path.display()))?;
        Ok(CsvLog { file, path: path.to_path_buf(), rows })
    }

    /// Append one row (fields already formatted).
    pub fn row(&mut self, fields: &[String]) -> Result<()> {
        let line = format!("{}\n", fields.join(","));
        self.file.write_all(line.as_bytes()).with_context(|| format!("{}: write", self.path.display()))?;
        self.rows += 1;
        Ok(())
    }

    /// Data rows written (the header not counted).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// fsync.
    pub fn sync(&mut self) -> Result<()> {
        self.file.sync_all().with_context(|| format!("{}: fsync", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::CsvLog;

    #[test]
    fn resume_keeps_the_recorded_rows_and_drops_the_rest() {
        let dir = std::env::temp_dir().join(format!("chrono-csvlog-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.csv");
        let mut c = CsvLog::create(&p, "a,b").unwrap();
        for k in 0..3 {
            c.row(&[k.to_string(), "x".into()]).unwrap();
        }
        drop(c);
        // A partial line from a kill mid-write is dropped with the rows after the state.
        std::fs::write(&p, [std::fs::read(&p).unwrap(), b"3,".to_vec()].concat()).unwrap();
        let mut c = CsvLog::resume(&p, "a,b", 2).unwrap();
        assert_eq!(c.rows(), 2);
        c.row(&["9".into(), "y".into()]).unwrap();
        drop(c);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b\n0,x\n1,x\n9,y\n");
        assert!(CsvLog::resume(&p, "a,b", 4).unwrap_err().to_string().contains("has 3 whole rows"));
        assert!(CsvLog::resume(&p, "a,c", 1).unwrap_err().to_string().contains("header"));
        assert_eq!(CsvLog::resume(&p, "a,b", 0).unwrap().rows(), 0);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b\n");
    }

    #[test]
    fn utc_stamps() {
        assert_eq!(super::utc_stamp(0), "19700101T000000Z");
        // date -u -d @1797148800 +%Y%m%dT%H%M%SZ
        assert_eq!(super::utc_stamp(1_797_148_800), "20261213T080000Z");
        assert_eq!(super::utc_stamp(951_782_400 + 3661), "20000229T010101Z");
    }
}
