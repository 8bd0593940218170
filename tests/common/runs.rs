//! What the integration tests that run the `chrono` binary share: running it, and comparing two
//! run directories the way the determinism contract reads (every CSV field but wall-clock, and
//! the checkpoint's bytes). Included with `#[path = "common/runs.rs"] mod runs;`.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A fresh (removed if there) folder `chrono-<prefix>-<pid>-<name>` under the temp dir.
pub fn tmp(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("chrono-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Write `text` to `path`, creating its folder.
pub fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// `chrono ARGS`, one thread per process (as `chrono experiment` runs them), no stdin.
pub fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_chrono"));
    c.args(args).env("RAYON_NUM_THREADS", "1").env("CANDLE_NUM_THREADS", "1").stdin(Stdio::null());
    c
}

/// Run `chrono ARGS` to the end.
pub fn chrono(args: &[&str]) -> Output {
    cmd(args).output().expect("run chrono")
}

/// [`chrono`], which must succeed.
pub fn ok(args: &[&str]) -> Output {
    let o = chrono(args);
    assert!(o.status.success(), "chrono {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A run CSV without its wall-clock column (the 4th), the only field that differs between runs.
pub fn without_wall(path: &Path) -> String {
    let csv = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    csv.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != 3).map(|(_, f)| f).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Runs `a` and `b` are the same run: `csv` equal but wall-clock, checkpoints byte for byte.
pub fn assert_same_run(a: &Path, b: &Path, csv: &str) {
    assert_eq!(without_wall(&a.join(csv)), without_wall(&b.join(csv)), "{csv} of {} and {}", a.display(), b.display());
    let ck = |d: &Path| std::fs::read(d.join("checkpoint.safetensors")).unwrap();
    assert!(ck(a) == ck(b), "checkpoints of {} and {} differ", a.display(), b.display());
}
