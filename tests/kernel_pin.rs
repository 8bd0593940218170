//! The AVX2/FMA pin is real: the `chrono` binary built without default features has no AVX-512
//! gemm kernels to dispatch to (no dependency turns gemm's `x86-v4` back on), and the default
//! build has them. Read from cargo's resolved feature graph (`cargo tree`, offline, from
//! Cargo.lock), which is what the build compiles. docs/implementation-details.md, "Determinism".
use std::path::Path;
use std::process::Command;

/// The features of `gemm-common` (where gemm's kernels are defined) in a build of `chrono-cli`.
fn gemm_features(extra: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let o = Command::new(cargo)
        .args(["tree", "--frozen", "-p", "chrono-cli", "-i", "gemm-common", "--depth", "0", "-e", "normal"])
        .args(["-f", "{p} [{f}]"])
        .args(extra)
        .current_dir(root)
        .output()
        .expect("run cargo tree");
    assert!(o.status.success(), "cargo tree: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).expect("utf-8")
}

#[test]
fn no_default_features_builds_no_avx512_kernels() {
    let pinned = gemm_features(&["--no-default-features"]);
    assert!(pinned.starts_with("gemm-common v0.19"), "{pinned}");
    assert!(!pinned.contains("x86-v4"), "the pinned build still enables gemm's AVX-512 kernels: {pinned}");
    let default = gemm_features(&[]);
    assert!(default.contains("x86-v4"), "the default build lost gemm's AVX-512 kernels: {default}");
}
