//! Run directories: `runs/<name>__s<seed>__<UTC time>/` with the resolved config, the exact
//! command line, the chrono version and git commit, and the run's outputs. Every file name of
//! a run directory is here, once.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{write_owned, Context, Result, Usage};
use crate::lock::RunLock;

/// Default parent of run directories.
pub const RUNS: &str = "runs";
/// The run's resolved config (every default filled in), written before anything else.
pub(crate) const CONFIG: &str = "config.toml";
/// The command line, the chrono version and the git commit that made the run.
pub(crate) const COMMAND: &str = "command.txt";
/// The reference policies' returns on a run's evaluation episodes, beside its CSV.
pub(crate) const REFERENCES: &str = "references.csv";
/// The learning curve of a training or pre-training run.
pub const TRAIN_CSV: &str = "train.csv";
/// The final checkpoint: written last, so its presence means the run is finished.
pub(crate) const CHECKPOINT: &str = "checkpoint.safetensors";
/// The folder of the saved training states (`--resume`), removed when the run finishes.
pub(crate) const STATES: &str = "state";

/// The learning curve of a fine-tuning run on `task`.
pub(crate) fn finetune_csv(task: usize) -> String {
    format!("eval-task{task}.csv")
}

/// What a run directory holds, told by its learning curve's file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RunKind {
    /// `chrono train`: `train.csv`.
    Training,
    /// `chrono eval --task T`: `eval-task<T>.csv`.
    FineTuning {
        /// The task fine-tuned on.
        task: usize,
    },
}

impl RunKind {
    /// The kind of the run in `dir`, `None` if it has no learning curve (yet).
    pub fn of(dir: &Path) -> Option<RunKind> {
        if dir.join(TRAIN_CSV).is_file() {
            return Some(RunKind::Training);
        }
        std::fs::read_dir(dir).ok()?.flatten().find_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let task = name.strip_prefix("eval-task")?.strip_suffix(".csv")?.parse().ok()?;
            Some(RunKind::FineTuning { task })
        })
    }
}

/// `YYYYmmddTHHMMSSZ` for a UNIX time (civil-from-days, H. Hinnant's algorithm).
pub(crate) fn utc_stamp(secs: u64) -> String {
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

/// The key of `command.txt` that records the digest of the config the run started from.
pub(crate) const CONFIG_DIGEST: &str = "config-digest";

/// The files a run writes into its own directory that are not named by its task: each must be
/// nothing yet or a regular file of the run's own, never a link or a special file.
const RUN_FILES: [&str; 5] = [COMMAND, CONFIG, REFERENCES, TRAIN_CSV, CHECKPOINT];

/// A run directory this process writes: its path, the config the run started from (its bytes,
/// held for the whole run: every saved state pins these, never what `config.toml` holds later),
/// and its lock ([`RunLock`]) for as long as the value lives.
#[derive(Debug)]
pub(crate) struct RunDir {
    path: PathBuf,
    pin: Vec<u8>,
    lock: RunLock,
    /// Whether [`create`] made the directory (else it existed, empty of runs).
    created: bool,
}

impl RunDir {
    /// Undo [`create`] for a run stopped before its first state, which leaves nothing to
    /// resume: remove the files `create` wrote, release the lock, and remove the directory if
    /// `create` made it and nothing else is in it. The same command then starts the run again
    /// (a directory holding a run's config.toml would refuse it). Returns whether the
    /// directory is gone.
    pub fn discard(self) -> bool {
        let RunDir { path, lock, created, .. } = self;
        for f in [COMMAND, CONFIG] {
            let _ = std::fs::remove_file(path.join(f));
        }
        drop(lock);
        created && std::fs::remove_dir(&path).is_ok()
    }
}

impl RunDir {
    /// The bytes of the config the run started from.
    pub fn pin(&self) -> &[u8] {
        &self.pin
    }
}

impl std::ops::Deref for RunDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

/// Refuse a run directory whose run files (and `state/`) are links or special files: chrono
/// writes only files of its own there. Checked before the first byte is written and again on
/// `--resume`.
fn check_run_files(dir: &Path, flag: &str) -> Result<()> {
    let evals = std::fs::read_dir(dir).into_iter().flatten().flatten().filter_map(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        (name.starts_with("eval-task") && name.ends_with(".csv")).then_some(name)
    });
    for name in RUN_FILES.iter().map(|s| s.to_string()).chain(evals) {
        crate::error::check_owned(&dir.join(name), flag)?;
    }
    if let Ok(m) = std::fs::symlink_metadata(dir.join(STATES)) {
        if !m.file_type().is_dir() {
            return Err(Usage(format!(
                "{flag} {}: is {}, not a directory; chrono writes only its own states there",
                dir.join(STATES).display(),
                chrono_files::kind_of(&m)
            ))
            .into());
        }
    }
    Ok(())
}

/// The command line as text. An argument that is not UTF-8 is refused by the binary before any
/// command runs; here it is shown lossily rather than trusted to be valid.
fn command_line() -> String {
    std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect::<Vec<_>>().join(" ")
}

/// A new default run directory `runs/<name>__s<seed>__<UTC time>`, or with `-2`, `-3`, ... when
/// a run started in the same second holds that name, so that two runs never collide.
fn default_dir(name: &str, seed: u64) -> PathBuf {
    let now = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let base = format!("{name}__s{seed}__{}", utc_stamp(now));
    let mut k = 1;
    loop {
        let dir = Path::new(RUNS).join(if k == 1 { base.clone() } else { format!("{base}-{k}") });
        // Claimed atomically: of two racing runs only one makes the directory.
        match std::fs::create_dir_all(Path::new(RUNS)).and_then(|()| std::fs::create_dir(&dir)) {
            Ok(()) => return dir,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => k += 1,
            // Reported by the caller's own create with the path named.
            Err(_) => return dir,
        }
    }
}

/// Create and claim the run directory: `out` if given (it must not hold a run yet), else a new
/// one under `runs/`. The lock is taken before anything is written and the "holds a run" check
/// is made under it, so of two commands racing for one directory exactly one writes and the
/// other changes nothing. Writes `config.toml` and `command.txt` (with the config's digest)
/// into it; the returned [`RunDir`] holds the config as the run's pin.
pub(crate) fn create(out: Option<&Path>, name: &str, seed: u64, config_toml: &str) -> Result<RunDir> {
    let (dir, created) = match out {
        Some(d) => (d.to_path_buf(), !d.exists()),
        None => (default_dir(name, seed), true),
    };
    if std::fs::metadata(&dir).is_ok_and(|m| !m.is_dir()) {
        return Err(Usage(format!("--out {}: is a file, not a directory; name a new directory", dir.display())).into());
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("--out {}: cannot create", dir.display()))?;
    let lock = RunLock::acquire(&dir, "--out")?;
    if std::fs::symlink_metadata(dir.join(CONFIG)).is_ok() {
        return Err(Usage(format!("--out {}: already holds a run; choose another directory", dir.display())).into());
    }
    check_run_files(&dir, "--out")?;
    let info = format!(
        "command = {:?}\nversion = {:?}\ngit-commit = {:?}\n{CONFIG_DIGEST} = {:?}\n",
        command_line(),
        env!("CARGO_PKG_VERSION"),
        env!("CHRONO_GIT_COMMIT"),
        crate::digest::digest(config_toml.as_bytes())
    );
    write_owned(&dir.join(COMMAND), info.as_bytes(), "run directory")?;
    write_owned(&dir.join(CONFIG), config_toml.as_bytes(), "run directory")?;
    Ok(RunDir { path: dir, pin: config_toml.as_bytes().to_vec(), lock, created })
}

/// Claim the run in `dir` to continue it (`--resume DIR`): its lock, before anything is read
/// or written, then the temp files a killed writer left (the lock says no writer is left).
/// The caller then reads the run's pin once ([`crate::state::pinned_config`]).
pub(crate) fn claim(dir: &Path) -> Result<RunLock> {
    if !dir.is_dir() {
        return Err(Usage(format!("--resume {}: no such directory", dir.display())).into());
    }
    let lock = RunLock::acquire(dir, "--resume")?;
    check_run_files(dir, "--resume")?;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if chrono_files::is_temp_name(&e.file_name().to_string_lossy()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    Ok(lock)
}

/// True (after saying so) when the run in `dir` finished: its final checkpoint exists.
pub fn finished(dir: &Path) -> bool {
    let done = dir.join(CHECKPOINT).is_file();
    if done {
        println!("{}: the run is finished ({} exists); nothing to resume", dir.display(), CHECKPOINT);
    }
    done
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_stamps() {
        assert_eq!(super::utc_stamp(0), "19700101T000000Z");
        // date -u -d @1797148800 +%Y%m%dT%H%M%SZ
        assert_eq!(super::utc_stamp(1_797_148_800), "20261213T080000Z");
        assert_eq!(super::utc_stamp(951_782_400 + 3661), "20000229T010101Z");
    }
}
