//! What the integration tests that build a Python venv share: where the target directory is
//! (the venvs live there, never in the source tree) and running a command that must succeed.
//! Included with `#[path = "common/venv.rs"] mod venv;`.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::Command;

/// The directory holding this test executable's profile: `<target>/release` (the test runs from
/// `<target>/release/deps/`).
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    exe.parent().and_then(Path::parent).expect("<target>/<profile>/deps/<test>").to_path_buf()
}

/// Run `cmd`; a failure to start or a non-zero exit fails the test naming the command.
pub fn run(cmd: &mut Command) {
    let shown = format!("{cmd:?}");
    match cmd.status() {
        Ok(s) if s.success() => {}
        Ok(s) => panic!("{shown}: {s}"),
        Err(e) => panic!("{shown}: could not start: {e}"),
    }
}

/// A venv at `dir` (made with `python3 -m venv` if it is not there yet), and the `PATH` that
/// puts its `bin` first (maturin's PEP 517 hook runs the `maturin` executable from PATH: the
/// venv's).
pub fn venv(dir: &Path) -> (PathBuf, String) {
    let bin = dir.join("bin");
    if !bin.join("python").exists() {
        run(Command::new("python3").args(["-m", "venv"]).arg(dir));
    }
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    (bin, path)
}

/// `python -m pip -q ARGS` in the venv of `bin`, with `path` as PATH.
pub fn pip(bin: &Path, path: &str, args: &[&str]) -> Command {
    let mut c = Command::new(bin.join("python"));
    c.args(["-m", "pip", "--disable-pip-version-check", "-q"]).args(args).env("PATH", path);
    c
}
