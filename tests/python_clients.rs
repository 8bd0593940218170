//! The training clients on chrono's Python package, from `cargo test`: a venv under the target
//! directory (never in the source tree) gets the pinned client requirements
//! (crates/python/requirements-clients.txt: torch, Stable-Baselines3, TorchRL, BenchMARL, on top
//! of the test requirements), then the package through `pip install crates/python`, then pytest
//! runs crates/python/tests-clients: a short Stable-Baselines3 PPO run through SuperSuit, the
//! TorchRL env's specs and rollouts, and short BenchMARL MAPPO and IPPO runs, each checking that
//! the team return rises.
//!
//! Needs `python3` (3.11 or later, with venv) and pip access to the pinned packages (torch's
//! PyPI wheel is several GB the first time; the venv is kept in the target directory); any
//! failure of python, pip or pytest fails this test with the command that failed.
use std::path::Path;
use std::process::Command;

#[path = "common/venv.rs"]
mod venv;

use venv::{profile_dir, run};

#[test]
fn training_clients_learn_on_the_python_package() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root");
    let crate_dir = root.join("crates/python");
    let target = profile_dir().parent().expect("<target>").to_path_buf();
    let venv = target.join("python-clients-venv");
    let (bin, path) = venv::venv(&venv);
    let pip = |args: &[&str]| venv::pip(&bin, &path, args);
    run(pip(&["install", "-r"]).arg(crate_dir.join("requirements-clients.txt")));
    run(pip(&["install", "--no-build-isolation", "--no-deps", "--force-reinstall"])
        .arg(&crate_dir)
        .env("CARGO_TARGET_DIR", &target));
    run(Command::new(bin.join("python"))
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(crate_dir.join("tests-clients"))
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env("PATH", &path)
        .current_dir(&target));
}
