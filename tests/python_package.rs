//! The Python package `chrono_marl` (crates/python) built from source and tested with pytest,
//! from `cargo test`: a venv under the target directory (never in the source tree) gets the
//! pinned test requirements (crates/python/requirements-test.txt), then the package through
//! `pip install crates/python` (maturin builds the extension in release), then pytest runs
//! crates/python/tests, which compare episodes with the `chrono` binary of this build. Then the
//! abi3 wheel `maturin build` makes, installed alone in a fresh venv with no Rust toolchain on
//! PATH, passes the same tests.
//!
//! Needs `python3` (3.11 or later, with venv) and pip access to the pinned packages; any failure
//! of python, pip or pytest fails this test with the command that failed.
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/venv.rs"]
mod venv;

use venv::{profile_dir, run};

#[test]
fn python_package_builds_from_source_and_passes_its_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root");
    let crate_dir = root.join("crates/python");
    let profile = profile_dir();
    let target = profile.parent().expect("<target>").to_path_buf();
    let venv = target.join("python-test-venv");
    let (bin, path) = venv::venv(&venv);
    let pip = |args: &[&str]| venv::pip(&bin, &path, args);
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
    let pytest = |python: &Path, path: &str| {
        let mut c = Command::new(python);
        c.args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
            .arg(crate_dir.join("tests"))
            .env("CHRONO_BIN", &chrono)
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("PATH", path)
            .current_dir(&target);
        c
    };
    run(&mut pytest(&bin.join("python"), &path));

    // The wheel users install: maturin builds one abi3 wheel (CPython 3.11 and later); a fresh
    // venv gets only that wheel and the pinned Python packages, with no Rust toolchain on PATH,
    // and passes the same tests.
    let wheels = target.join("wheels");
    let _ = std::fs::remove_dir_all(&wheels);
    run(Command::new(bin.join("maturin"))
        .args(["build", "--release", "--quiet", "--manifest-path"])
        .arg(crate_dir.join("Cargo.toml"))
        .arg("--out")
        .arg(&wheels)
        .env("CARGO_TARGET_DIR", &target)
        .env("PATH", &path));
    let wheel: Vec<PathBuf> = std::fs::read_dir(&wheels)
        .expect("the wheels folder")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "whl"))
        .collect();
    assert_eq!(wheel.len(), 1, "one wheel: {wheel:?}");
    let name = wheel[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.contains("-cp311-abi3-"), "an abi3 wheel for CPython 3.11+: {name}");
    let fresh = target.join("python-wheel-venv");
    let _ = std::fs::remove_dir_all(&fresh);
    run(Command::new("python3").args(["-m", "venv"]).arg(&fresh));
    let fresh_bin = fresh.join("bin");
    // PATH without any folder that holds a Rust toolchain.
    let no_rust: Vec<String> = std::env::var("PATH")
        .unwrap_or_default()
        .split(':')
        .filter(|d| !["cargo", "rustc"].iter().any(|t| Path::new(d).join(t).exists()))
        .map(String::from)
        .collect();
    let no_rust = format!("{}:{}", fresh_bin.display(), no_rust.join(":"));
    let mut pip = Command::new(fresh_bin.join("python"));
    pip.args(["-m", "pip", "--disable-pip-version-check", "-q", "install", "-r"])
        .arg(crate_dir.join("requirements-test.txt"))
        .arg(&wheel[0])
        .env("PATH", &no_rust)
        .env_remove("CARGO")
        .env_remove("RUSTC");
    run(&mut pip);
    let which = Command::new("sh").args(["-c", "command -v cargo rustc"]).env("PATH", &no_rust).output().unwrap();
    assert!(
        which.stdout.is_empty(),
        "a Rust toolchain on the wheel test's PATH: {}",
        String::from_utf8_lossy(&which.stdout)
    );
    run(pytest(&fresh_bin.join("python"), &no_rust).env_remove("CARGO").env_remove("RUSTC"));
}
