//! The Python package `chrono_marl` (crates/python) built from source and tested with pytest,
//! from `cargo test`: a venv under the target directory (never in the source tree) gets the
//! pinned test requirements (crates/python/requirements-test.txt), then the package through
//! `pip install crates/python` (maturin builds the extension in release), then pytest runs
//! crates/python/tests, which compare episodes with the `chrono` binary of this build.
//!
//! Needs `python3` (3.11 or later, with venv) and pip access to the pinned packages; any failure
//! of python, pip or pytest fails this test with the command that failed.
use std::path::{Path, PathBuf};
use std::process::Command;

/// The directory holding this test executable's profile: `<target>/release` (the test runs from
/// `<target>/release/deps/`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    exe.parent().and_then(Path::parent).expect("<target>/<profile>/deps/<test>").to_path_buf()
}

fn run(cmd: &mut Command) {
    let shown = format!("{cmd:?}");
    match cmd.status() {
        Ok(s) if s.success() => {}
        Ok(s) => panic!("{shown}: {s}"),
        Err(e) => panic!("{shown}: could not start: {e}"),
    }
}

#[test]
fn python_package_builds_from_source_and_passes_its_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root");
    let crate_dir = root.join("crates/python");
    let profile = profile_dir();
    let target = profile.parent().expect("<target>").to_path_buf();
    let venv = target.join("python-test-venv");
    let bin = venv.join("bin");
    if !bin.join("python").exists() {
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv));
    }
    // maturin's PEP 517 hook runs the `maturin` executable from PATH: the venv's.
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let pip = |args: &[&str]| {
        let mut c = Command::new(bin.join("python"));
        c.args(["-m", "pip", "--disable-pip-version-check", "-q"]).args(args).env("PATH", &path);
        c
    };
    run(pip(&["install", "-r"]).arg(crate_dir.join("requirements-test.txt")));
    // The extension is built into this target directory, so a rebuild is incremental.
    run(pip(&["install", "--no-build-isolation", "--no-deps", "--force-reinstall"])
        .arg(&crate_dir)
        .env("CARGO_TARGET_DIR", &target));
    let chrono = profile.join("chrono");
    if !chrono.exists() {
        let mut build = Command::new(env!("CARGO"));
        build.args(["build", "-p", "chrono-cli", "--bin", "chrono"]).env("CARGO_TARGET_DIR", &target);
        if profile.ends_with("release") {
            build.arg("--release");
        }
        run(&mut build);
    }
    run(Command::new(bin.join("python"))
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(crate_dir.join("tests"))
        .env("CHRONO_BIN", &chrono)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env("PATH", &path)
        .current_dir(&target));
}
