//! The real `chrono` binary: `tasks` and `rollout` (trace layout, determinism, bad input).
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn chrono(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chrono")).args(args).output().expect("run chrono")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("chrono-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn rollout(out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["rollout", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = chrono(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(out).unwrap()
}

/// FNV-1a, 64 bit: a dependency-free digest for the golden trace below.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

#[test]
fn trace_layout_and_determinism() {
    let a = tmp("a.csv");
    let t1 = rollout(&a, &["--task", "4", "--seed", "3", "--episodes", "2", "--policy", "random"]);
    let t2 = rollout(&a, &["--task", "4", "--seed", "3", "--episodes", "2", "--policy", "random"]);
    assert_eq!(t1, t2, "same arguments, same seed: byte-identical trace");
    let t3 = rollout(&a, &["--task", "4", "--seed", "4", "--episodes", "2", "--policy", "random"]);
    assert_ne!(t1, t3, "another seed, another trace");

    let mut lines = t1.lines();
    assert_eq!(lines.next().unwrap(), "episode,step,entity,x,y,vx,vy,ax,ay,reward");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * (6 + 25 * 3), "2 episodes: 6 reset rows + 25 steps x 3 agents");
    for r in &rows {
        assert_eq!(r.len(), 10, "{r:?}");
        let step: usize = r[1].parse().unwrap();
        if step == 0 && r[2].starts_with("landmark") {
            assert!(r[5..].iter().all(|f| f.is_empty()), "landmark rows hold only x, y: {r:?}");
        } else if step == 0 {
            assert!(r[7..].iter().all(|f| f.is_empty()), "reset rows have no action or reward: {r:?}");
            assert_eq!((r[5], r[6]), ("0.0", "0.0"));
        } else {
            assert!(step <= 25);
            for f in &r[3..] {
                let v: f64 = f.parse().unwrap();
                assert_eq!(format!("{v:?}"), *f, "floats are written in their shortest exact form");
            }
            let (ax, ay): (f64, f64) = (r[7].parse().unwrap(), r[8].parse().unwrap());
            assert!(ax.abs() <= 1.0 && ay.abs() <= 1.0, "applied actions are clipped");
        }
    }
    assert_eq!(rows.last().unwrap()[..3], ["1", "25", "agent2"]);
}

/// A golden digest of a short trace: any change to the physics, the reward, the reset or the
/// RNG streams changes it. If such a change is intended, regenerate with
/// `chrono rollout --task 4 --seed 7 --episodes 2 --policy random --out t.csv` and put the
/// digest this test prints in its place (and say why in the commit).
#[test]
fn golden_trace_digest() {
    let t = rollout(&tmp("golden.csv"), &["--task", "4", "--seed", "7", "--episodes", "2", "--policy", "random"]);
    let got = fnv1a(t.as_bytes());
    assert_eq!(got, GOLDEN, "trace digest changed: {got:#018x}");
}
const GOLDEN: u64 = 0x074810419e011588;

#[test]
fn policies_and_mean_return() {
    let out = tmp("p.csv");
    let mut means = Vec::new();
    for p in ["zero", "random", "scripted"] {
        let o = chrono(&[
            "rollout",
            "--task",
            "4",
            "--seed",
            "1",
            "--episodes",
            "20",
            "--policy",
            p,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        let s = String::from_utf8(o.stdout).unwrap();
        let mean: f64 = s.split("mean team return ").nth(1).unwrap().split(';').next().unwrap().parse().unwrap();
        means.push(mean);
    }
    // The scripted controller is far better than standing still, which beats random pushing.
    assert!(means[2] > means[0] + 40.0 && means[0] > means[1], "{means:?}");
}

fn mean_return(args: &[&str]) -> f64 {
    let o = chrono(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8(o.stdout).unwrap();
    s.split("mean team return ").nth(1).unwrap().split(';').next().unwrap().parse().unwrap()
}

#[test]
fn planner_is_deterministic_and_plans_for_the_order_it_is_given() {
    let out = tmp("planner.csv");
    let o = out.to_str().unwrap();
    let base = ["rollout", "--task", "4", "--seed", "2", "--episodes", "6", "--beta", "3", "--out", o];
    let run = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        let m = mean_return(&a);
        (m, std::fs::read_to_string(&out).unwrap())
    };
    let small = ["--policy", "planner", "--planner-samples", "16", "--planner-iterations", "2"];
    let (planned, trace) = run(&small);
    assert_eq!(run(&small).1, trace, "same seed, same plan, byte-identical trace");
    let (scripted, _) = run(&["--policy", "scripted"]);
    // With the whole episode in view the planner never scores below the controller it starts from.
    assert!(planned >= scripted, "planner {planned} < scripted {scripted}");
    // Planning for another order (task 3, (1,2,0)) and being scored on task 4's costs return.
    let mut wrong = small.to_vec();
    wrong.extend(["--planner-task", "3"]);
    let (misled, _) = run(&wrong);
    assert!(misled < planned - 1.0, "wrong order {misled} vs true {planned}");
}

#[test]
fn planner_flags_out_of_range_name_the_flag() {
    let out = tmp("planner-bad.csv");
    let _ = std::fs::remove_file(&out);
    let o = out.to_str().unwrap();
    for (flag, value, needle) in [
        ("--planner-samples", "0", "--planner-samples 0: must be between 1 and 65536"),
        ("--planner-horizon", "0", "--planner-horizon 0: must be between 1 and 1000"),
        ("--planner-iterations", "101", "--planner-iterations 101: must be between 1 and 100"),
        ("--planner-elites", "99", "--planner-elites 99: must be between 1 and samples"),
        ("--planner-init-std", "0", "--planner-init-std 0: must be > 0"),
        ("--planner-task", "6", "--planner-task 6: must be between 0 and 5"),
    ] {
        for cmd in ["rollout", "render"] {
            let out_arg = if cmd == "render" { "/tmp/never.svg" } else { o };
            let r = chrono(&[cmd, "--task", "4", "--seed", "1", "--policy", "planner", flag, value, "--out", out_arg]);
            let err = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(2), "{cmd} {flag} {value}: {err}");
            assert!(err.contains(needle), "{cmd} {flag} {value}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(!out.exists());
        }
    }
}

#[test]
fn bad_arguments_give_one_line_and_no_file() {
    let out = tmp("bad.csv");
    let _ = std::fs::remove_file(&out);
    let o = out.to_str().unwrap();
    for (args, code, needle) in [
        (vec!["rollout", "--task", "6", "--seed", "1", "--out", o], 2, "--task 6: must be between 0 and 5"),
        (
            vec!["rollout", "--task", "0", "--agents", "1", "--seed", "1", "--out", o],
            2,
            "--agents 1: must be between 2 and 8",
        ),
        (vec!["rollout", "--task", "0", "--beta", "-1", "--seed", "1", "--out", o], 2, "--beta -1: must be"),
        (vec!["rollout", "--task", "0", "--seed", "1", "--policy", "nope", "--out", o], 2, "--policy nope"),
        (
            vec!["rollout", "--task", "0", "--seed", "1", "--out", "/nonexistent-dir/x.csv"],
            2,
            "--out /nonexistent-dir/x.csv",
        ),
        (vec!["rollout", "--task", "x", "--seed", "1", "--out", o], 2, "--task"),
        (vec!["tasks", "--agents", "9"], 2, "--agents 9"),
    ] {
        let r = chrono(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("RUST_BACKTRACE"), "{err}");
        assert!(!out.exists(), "{args:?} left a file behind");
    }
    let r = chrono(&["rollout", "--task", "0", "--seed", "1", "--out", "/nonexistent-dir/x.csv"]);
    assert_eq!(String::from_utf8_lossy(&r.stderr).trim().lines().count(), 1, "one line");
}

#[test]
fn tasks_lists_the_catalogue() {
    let o = chrono(&["tasks"]);
    let s = String::from_utf8(o.stdout).unwrap();
    assert!(s.contains("4\t(2,0,1)\ttest") && s.contains("3\t(1,2,0)\ttrain"), "{s}");
    assert_eq!(s.lines().filter(|l| l.contains("train") && !l.starts_with('#') && !l.starts_with("task")).count(), 4);
}

#[test]
fn orders_tables_and_bad_input() {
    let md = tmp("orders.md");
    let o = chrono(&[
        "orders",
        "--agents",
        "3",
        "--beta",
        "3",
        "--tasks",
        "4",
        "--wrong",
        "0,4",
        "--episodes",
        "3",
        "--planner-samples",
        "8",
        "--planner-iterations",
        "1",
        "--out",
        md.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&md).unwrap();
    assert_eq!(text, String::from_utf8(o.stdout).unwrap());
    // Task 4 is scored; its wrong orders are 0 only (never itself); every episode at or above scripted.
    assert!(text.contains("wrong orders planned for: 0,4"), "{text}");
    assert!(text.lines().any(|l| l.starts_with("| 4 (2,0,1) |") && l.ends_with("| 3/3 |")), "{text}");
    for (args, needle) in [
        (vec!["orders", "--tasks", "6"], "--tasks 6: must be between 0 and 5"),
        (vec!["orders", "--wrong", "x"], "--wrong x: must be task indices or none"),
        (vec!["orders", "--planner-horizon", "0"], "--planner-horizon 0: must be between 1 and 1000"),
        (vec!["orders", "--episodes", "0"], "--episodes 0: must be at least 1"),
    ] {
        let r = chrono(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle) && err.trim().lines().count() == 1, "{args:?}: {err}");
    }
}
