//! Exact resume: a run stopped (by `--stop-after`, a test hook that stops like SIGINT, or by a
//! real SIGTERM) and resumed gives the CSV (but wall_s) and the checkpoint bytes of the run that
//! was never stopped; for single-task MADDPG, META on two threads and fine-tuning. Also: a kill
//! while a state is written leaves the previous one loadable, a numeric fault leaves the state of
//! the last finite episode, and the error paths of `--resume` give one line and exit code 1 or 2.
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/runs.rs"]
mod runs;
use runs::{assert_same_run, chrono, ok, s, without_wall};

fn tmp(name: &str) -> PathBuf {
    let d = tmp_path(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// [`tmp`]'s directory, left as it is.
fn tmp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("chrono-resume-{}-{name}", std::process::id()))
}

fn write_cfg(name: &str, text: &str) -> PathBuf {
    let p = tmp(name).join("cfg.toml");
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, text).unwrap();
    p
}

const TINY: &str = r#"
[run]
kind = "maddpg"
[tasks]
task = 4
[train]
episodes = 12
eval-every = 2
[schedule]
warmup = 64
update-every = 5
[eval]
episodes = 3
[maddpg]
batch-size = 32
hidden = 16
"#;

const META: &str = r#"
[run]
kind = "meta"
[pretrain]
epochs = 6
eval-every = 2
tasks-per-epoch = 3
threads = 2
[schedule]
warmup = 30
update-every = 3
updates = 2
[eval]
episodes = 2
[maddpg]
batch-size = 16
hidden = 8
"#;

/// The CSV without its wall-clock column (the only field that may differ).
fn states(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join("state"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn maddpg_stopped_and_resumed_equals_uninterrupted_and_drops_rows_after_the_state() {
    let cfg = write_cfg("m-cfg", TINY);
    let (a, b) = (tmp("m-a"), tmp("m-b"));
    ok(&["train", "--config", s(&cfg), "--seed", "5", "--out", s(&a)]);
    // Stopped after 9 of 12 episodes, with states every 3: 0, 3, 6, 9.
    let o = chrono(&[
        "train",
        "--config",
        s(&cfg),
        "--seed",
        "5",
        "--out",
        s(&b),
        "--checkpoint-every",
        "3",
        "--stop-after",
        "9",
    ]);
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!b.join("checkpoint.safetensors").exists(), "a stopped run is not finished");
    // Only the last 3 states are kept.
    assert_eq!(states(&b), ["state-0000000003", "state-0000000006", "state-0000000009"]);
    // As if killed before the state of episode 9 was written: the newest state is episode 6's,
    // and the CSV has a row it does not count (episode 8) and half a line.
    std::fs::remove_dir_all(b.join("state/state-0000000009")).unwrap();
    std::fs::write(b.join("train.csv"), [std::fs::read(b.join("train.csv")).unwrap(), b"8,200,2".to_vec()].concat())
        .unwrap();
    let o = ok(&["train", "--resume", s(&b)]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("state-0000000006"), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_run(&a, &b, "train.csv");
    assert!(!b.join("state").exists(), "a finished run keeps no states");
    // A finished run says so and does nothing.
    let o = ok(&["train", "--resume", s(&b)]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("finished"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_same_run(&a, &b, "train.csv");
}

#[test]
fn a_truncated_newest_state_falls_back_to_the_previous_one() {
    let cfg = write_cfg("f-cfg", TINY);
    let (a, b) = (tmp("f-a"), tmp("f-b"));
    ok(&["train", "--config", s(&cfg), "--seed", "8", "--out", s(&a)]);
    let o = chrono(&[
        "train",
        "--config",
        s(&cfg),
        "--seed",
        "8",
        "--out",
        s(&b),
        "--checkpoint-every",
        "4",
        "--stop-after",
        "9",
    ]);
    assert_eq!(o.status.code(), Some(130));
    // A crash while the newest state was written: its replay buffer cut short, and a temp
    // folder of a state that never got renamed into place.
    let newest = b.join("state/state-0000000009");
    let rb = std::fs::read(newest.join("replay-0.bin")).unwrap();
    std::fs::write(newest.join("replay-0.bin"), &rb[..rb.len() / 2]).unwrap();
    let partial = b.join("state/.tmp-state-0000000010-1");
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("learner-0.safetensors"), b"half").unwrap();
    let o = ok(&["train", "--resume", s(&b)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("replay-0.bin") && err.contains("truncated or corrupt"), "{err}");
    assert!(err.contains("resuming") && err.contains("state-0000000008"), "{err}");
    assert!(!partial.exists(), "the partial state is cleaned up");
    assert_same_run(&a, &b, "train.csv");
}

#[test]
fn meta_on_two_threads_stopped_and_resumed_equals_uninterrupted() {
    let cfg = write_cfg("meta-cfg", META);
    let (a, b) = (tmp("meta-a"), tmp("meta-b"));
    ok(&["train", "--config", s(&cfg), "--seed", "3", "--out", s(&a)]);
    let o = chrono(&["train", "--config", s(&cfg), "--seed", "3", "--out", s(&b), "--stop-after", "3"]);
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let st = std::fs::read_to_string(b.join("state/state-0000000003/state.toml")).unwrap();
    assert!(st.contains("kind = \"meta\"") && st.contains("has-theta = true"), "{st}");
    assert_eq!(st.matches("[[learner]]").count(), 4, "one learner per training task");
    ok(&["train", "--resume", s(&b)]);
    assert_same_run(&a, &b, "train.csv");
}

#[test]
fn meta_with_matd3_stopped_and_resumed_equals_uninterrupted() {
    // Twin critics, target-action noise (drawn from the replay stream) and delayed actors: the
    // saved state carries everything they need, and the checkpoint says it has twin critics.
    let cfg = write_cfg("matd3-cfg", META);
    let (a, b) = (tmp("matd3-a"), tmp("matd3-b"));
    let sets = ["maddpg.twin-critics=true", "maddpg.target-noise=0.2", "maddpg.policy-delay=2", "maddpg.tau=0.001"];
    let with = |mut v: Vec<String>| {
        for x in sets {
            v.extend(["--set".to_string(), x.to_string()]);
        }
        v
    };
    let run = |v: Vec<String>| chrono(&v.iter().map(String::as_str).collect::<Vec<_>>());
    let base = |out: &Path| ["train", "--config", s(&cfg), "--seed", "3", "--out", s(out)].map(String::from).to_vec();
    let o = run(with(base(&a)));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut stop = with(base(&b));
    stop.extend(["--stop-after".to_string(), "3".to_string()]);
    assert_eq!(run(stop).status.code(), Some(130));
    ok(&["train", "--resume", s(&b)]);
    assert_same_run(&a, &b, "train.csv");
    let plain = tmp("matd3-plain");
    ok(&["train", "--config", s(&cfg), "--seed", "3", "--out", s(&plain)]);
    assert_ne!(without_wall(&a.join("train.csv")), without_wall(&plain.join("train.csv")), "MATD3 changed nothing");
    // Fine-tuning a twin-critic checkpoint with a one-critic config is a clear error.
    let ck = a.join("checkpoint.safetensors");
    let o = chrono(&[
        "eval",
        "--task",
        "5",
        "--checkpoint",
        s(&ck),
        "--config",
        s(&cfg),
        "--episodes",
        "2",
        "--out",
        s(&tmp("matd3-bad")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("twin-critics") && !err.contains("panicked"), "{err}");
}

#[test]
fn fine_tuning_stopped_and_resumed_equals_uninterrupted() {
    fine_tune_stop_resume("ft", &[]);
    // Fine-tuning with its own settings: its own rates, a decaying rate and the team reward.
    let plus = ["finetune.actor-lr=1e-4", "finetune.critic-lr=3e-3", "finetune.reward=team", "finetune.lr-decay=150"];
    fine_tune_stop_resume("ftp", &plus);
    let csv = |tag: &str| without_wall(&tmp_path(tag).join("eval-task5.csv"));
    assert_ne!(csv("ft-a"), csv("ftp-a"), "the fine-tuning settings changed nothing");
    // Evaluation-gated: 8 episodes are T T G G G G T T, so the stop after 5 is inside the gate
    // (its incumbent and partial sums are in the saved state).
    fine_tune_stop_resume("ftg", &["finetune.gate-every=2", "finetune.gate-episodes=2"]);
    assert_ne!(csv("ft-a"), csv("ftg-a"), "the gate changed nothing");
}

fn fine_tune_stop_resume(tag: &str, sets: &[&str]) {
    // Fine-tune from a trained checkpoint, so the rows count updates from a non-zero base.
    let cfg = write_cfg(&format!("{tag}-cfg"), TINY);
    let pre = tmp(&format!("{tag}-pre"));
    ok(&["train", "--config", s(&cfg), "--seed", "2", "--episodes", "4", "--out", s(&pre)]);
    let ck = pre.join("checkpoint.safetensors");
    let (a, b) = (tmp(&format!("{tag}-a")), tmp(&format!("{tag}-b")));
    let args = |out: &Path| {
        let mut v = vec![
            "eval".to_string(),
            "--task".into(),
            "5".into(),
            "--checkpoint".into(),
            s(&ck).into(),
            "--episodes".into(),
            "8".into(),
            "--eval-every".into(),
            "2".into(),
            "--seed".into(),
            "4".into(),
            "--out".into(),
            s(out).into(),
        ];
        for x in sets {
            v.extend(["--set".to_string(), x.to_string()]);
        }
        v
    };
    let a_args = args(&a);
    ok(&a_args.iter().map(String::as_str).collect::<Vec<_>>());
    let mut b_args = args(&b);
    b_args.extend(["--stop-after".into(), "5".into()]);
    let o = chrono(&b_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    // The wrong subcommand says which one to use.
    let o = chrono(&["train", "--resume", s(&b)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("chrono eval --resume"));
    ok(&["eval", "--resume", s(&b)]);
    assert_same_run(&a, &b, "eval-task5.csv");
}

#[test]
fn sigterm_mid_run_saves_a_state_exits_143_and_resume_finishes_the_same_run() {
    let cfg = write_cfg("sig-cfg", &TINY.replace("episodes = 12\neval-every = 2", "episodes = 1500\neval-every = 50"));
    let (a, b) = (tmp("sig-a"), tmp("sig-b"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_chrono"))
        .args(["train", "--config", s(&cfg), "--seed", "1", "--out", s(&b), "--checkpoint-every", "0"])
        .env("RAYON_NUM_THREADS", "1")
        .env("CANDLE_NUM_THREADS", "1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for a row written by training (the second), then SIGTERM.
    let rows = || std::fs::read_to_string(b.join("train.csv")).map(|t| t.lines().count()).unwrap_or(0);
    while rows() < 3 {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be signalled");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let kill = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(!b.join("checkpoint.safetensors").exists());
    let saved = states(&b);
    assert_eq!(saved.len(), 2, "the start's state and the stop's: {saved:?}");
    ok(&["train", "--resume", s(&b)]);
    ok(&["train", "--config", s(&cfg), "--seed", "1", "--out", s(&a)]);
    assert_same_run(&a, &b, "train.csv");
}

#[test]
fn a_numeric_fault_names_what_and_where_and_leaves_the_last_finite_state() {
    let cfg = write_cfg("nan-cfg", TINY);
    let d = tmp("nan");
    let o = chrono(&[
        "train",
        "--config",
        s(&cfg),
        "--seed",
        "5",
        "--out",
        s(&d),
        "--checkpoint-every",
        "0",
        "--set",
        "maddpg.actor-lr=1e30",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("{err}"));
    assert!(line.contains("non-finite") && line.contains("of agent") && line.contains("at episode 2 step"), "{line}");
    assert!(line.contains("last finite unit (2)") && line.contains("state-0000000002"), "{line}");
    let csv = std::fs::read_to_string(d.join("train.csv")).unwrap();
    assert!(!csv.to_lowercase().contains("nan") && !csv.contains("inf"), "{csv}");
    // The state of episode 2 (rebuilt from the start's) records the CSV as it is.
    let st = std::fs::read_to_string(d.join("state/state-0000000002/state.toml")).unwrap();
    assert!(st.contains("done = 2") && st.contains(&format!("csv-rows = {}", csv.lines().count() - 1)), "{st}");
    // It is the state the run had: the same bytes as one written after episode 2 directly.
    let e = tmp("nan-every");
    let o = chrono(&[
        "train",
        "--config",
        s(&cfg),
        "--seed",
        "5",
        "--out",
        s(&e),
        "--checkpoint-every",
        "1",
        "--set",
        "maddpg.actor-lr=1e30",
    ]);
    assert_eq!(o.status.code(), Some(1));
    for f in ["learner-0.safetensors", "replay-0.bin"] {
        let (x, y) = (d.join("state/state-0000000002").join(f), e.join("state/state-0000000002").join(f));
        assert!(std::fs::read(&x).unwrap() == std::fs::read(&y).unwrap(), "{f} differs");
    }
}

#[test]
fn resume_error_paths_give_one_line() {
    let d = tmp("err");
    std::fs::create_dir_all(&d).unwrap();
    let o = chrono(&["train", "--resume", s(&d)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a run directory") && err.trim().lines().count() == 1, "{err}");
    let o = chrono(&["eval", "--resume", s(&d)]);
    assert_eq!(o.status.code(), Some(2));
    // Every state damaged: a clear error, exit 1.
    let cfg = write_cfg("err-cfg", TINY);
    let b = tmp("err-b");
    let o = chrono(&["train", "--config", s(&cfg), "--seed", "5", "--out", s(&b), "--stop-after", "2"]);
    assert_eq!(o.status.code(), Some(130));
    for st in states(&b) {
        std::fs::write(b.join("state").join(st).join("state.toml"), "format = 1").unwrap();
    }
    let o = chrono(&["train", "--resume", s(&b)]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    let last = err.trim().lines().last().unwrap();
    assert!(last.starts_with("error:") && last.contains("no loadable state"), "{err}");
}
