//! A real single-node Slurm: `tests/slurm/run.sh` starts munged, slurmctld and slurmd (no
//! systemd), runs a tiny experiment as a job array with a step, cancels one task mid-run,
//! resubmits it, and checks the merged report against the same experiment on one machine (every
//! CSV equal but wall-clock, every checkpoint identical). Where the daemons cannot be started
//! (not root, Slurm not installed) it prints why and passes as skipped.
use std::path::Path;
use std::process::Command;

/// The script's exit code for "skipped".
const SKIPPED: i32 = 77;

#[test]
fn a_slurm_array_with_a_step_a_cancel_and_a_resubmit_equals_one_machine() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/slurm/run.sh");
    let work = std::env::temp_dir().join(format!("chrono-slurm-{}", std::process::id()));
    let o = Command::new("bash")
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_chrono"))
        .arg(&work)
        .output()
        .expect("run tests/slurm/run.sh");
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    if o.status.code() == Some(SKIPPED) {
        println!("{}", err.trim());
        return;
    }
    assert!(o.status.success(), "tests/slurm/run.sh failed:\n{out}\n{err}");
    println!("{out}");
    let _ = std::fs::remove_dir_all(&work);
}
