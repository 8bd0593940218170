//! The real `chrono train` binary on tiny configs: outputs, determinism, bad configs.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

#[path = "common/runs.rs"]
mod runs;
use runs::write;

fn chrono(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chrono"))
        .args(args)
        .env("RAYON_NUM_THREADS", "1")
        .env("CANDLE_NUM_THREADS", "1")
        .output()
        .expect("run chrono")
}

fn tmp(name: &str) -> PathBuf {
    runs::tmp("train", name)
}

const TINY: &str = r#"
[run]
kind = "maddpg"
[tasks]
task = 4
[train]
episodes = 12
eval-every = 4
[schedule]
warmup = 64
update-every = 5
[eval]
episodes = 5
[maddpg]
batch-size = 32
hidden = 16
"#;

/// The CSV without its wall-clock column (the only field that may differ between two runs).
fn without_wall(csv: &str) -> String {
    csv.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != 3).map(|(_, f)| f).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn tiny_training_run_writes_its_outputs_and_repeats_bit_for_bit() {
    let cfg = tmp("cfg").join("tiny.toml");
    write(&cfg, TINY);
    let (a, b) = (tmp("a"), tmp("b"));
    for d in [&a, &b] {
        let o = chrono(&["train", "--config", cfg.to_str().unwrap(), "--seed", "5", "--out", d.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("env steps/s") && out.contains("updates/s"), "{out}");
    }
    let csv = std::fs::read_to_string(a.join("train.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], "episode,env_steps,updates,wall_s,mean_return,ci95,std,n");
    assert_eq!(rows.len(), 1 + 4, "rows at episodes 0, 4, 8, 12");
    let last: Vec<&str> = rows[4].split(',').collect();
    assert_eq!((last[0], last[1]), ("12", "300"));
    assert!(last[2].parse::<u64>().unwrap() > 0, "it updated");
    assert_eq!(without_wall(&csv), without_wall(&std::fs::read_to_string(b.join("train.csv")).unwrap()));
    let ck = std::fs::read(a.join("checkpoint.safetensors")).unwrap();
    let ck2 = std::fs::read(b.join("checkpoint.safetensors")).unwrap();
    let first_diff = ck.iter().zip(&ck2).position(|(x, y)| x != y);
    assert!(
        ck.len() == ck2.len() && first_diff.is_none(),
        "checkpoints differ (sizes {} {}, first differing byte {first_diff:?})",
        ck.len(),
        ck2.len()
    );
    let resolved = std::fs::read_to_string(a.join("config.toml")).unwrap();
    assert!(resolved.contains("seed = 5") && resolved.contains("[maddpg]"), "{resolved}");
    assert!(std::fs::read_to_string(a.join("command.txt")).unwrap().contains("git-commit"));
    let refs = std::fs::read_to_string(a.join("references.csv")).unwrap();
    assert!(refs.starts_with("policy,mean_return") && refs.contains("scripted,"), "{refs}");
    // The planner's row, the ceiling: with the whole episode in view it is never below scripted.
    let mean = |policy: &str| -> f64 {
        let row = refs.lines().find(|l| l.starts_with(&format!("{policy},"))).unwrap_or_else(|| panic!("{refs}"));
        row.split(',').nth(1).unwrap().parse().unwrap()
    };
    assert!(mean("planner") >= mean("scripted"), "{refs}");
    // A planner budget out of range is refused before anything runs, naming the key.
    let bad = tmp("bad-planner");
    let o = chrono(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--set",
        "planner.samples=0",
        "--out",
        bad.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--set planner.samples=0: must be between 1 and 65536") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(!bad.exists());
    // Another seed gives another run.
    let c = tmp("c");
    assert!(chrono(&["train", "--config", cfg.to_str().unwrap(), "--seed", "6", "--out", c.to_str().unwrap()])
        .status
        .success());
    assert_ne!(without_wall(&csv), without_wall(&std::fs::read_to_string(c.join("train.csv")).unwrap()));
    // A run directory is never overwritten.
    let o = chrono(&["train", "--config", cfg.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already holds a run"));
}

#[test]
fn a_run_without_a_seed_records_the_one_it_drew() {
    let cfg = tmp("cfg2").join("tiny.toml");
    write(&cfg, TINY);
    let d = tmp("noseed");
    assert!(chrono(&["train", "--config", cfg.to_str().unwrap(), "--episodes", "1", "--out", d.to_str().unwrap()])
        .status
        .success());
    let resolved = std::fs::read_to_string(d.join("config.toml")).unwrap();
    assert!(resolved.lines().any(|l| l.starts_with("seed = ")), "{resolved}");
}

#[test]
fn bad_configs_fail_with_one_line_naming_the_key() {
    let dir = tmp("bad");
    for (text, sets, needle) in [
        ("[env]\nbetta = 1.0\n", vec![], "unknown field `betta`"),
        ("[env]\nbeta = -1.0\n", vec![], "env.beta = -1"),
        ("[tasks]\ntask = 9\n", vec![], "tasks.task = 9: must be between 0 and 5"),
        ("", vec!["--set", "maddpg.gamma=2"], "--set maddpg.gamma=2: must be"),
        ("", vec!["--set", "schedule.update-every=0"], "--set schedule.update-every=0: must be"),
        ("[env\n", vec![], ":1:"),
    ] {
        let cfg = dir.join("bad.toml");
        write(&cfg, text);
        let mut args = vec!["train", "--config", cfg.to_str().unwrap(), "--out", "/nonexistent/never"];
        args.extend(sets.iter());
        let o = chrono(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
        // A value from the file names the file; one from --set names the --set.
        assert!(!sets.is_empty() || err.contains("bad.toml"), "names the file: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
    let o = chrono(&["train", "--config", "/nonexistent.toml"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn shipped_configs_parse() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let p = e.unwrap().path();
        // Experiment files (`[experiment]`) are parsed by tests/cli_experiment.rs.
        let is_experiment = std::fs::read_to_string(&p).is_ok_and(|t| t.contains("[experiment]"));
        if p.extension().is_some_and(|x| x == "toml") && !is_experiment {
            // A budget of 0 is rejected after parsing: a cheap way to parse without training
            // (MAPPO's budget is [mappo-train]'s iterations).
            let mappo = std::fs::read_to_string(&p).is_ok_and(|t| t.contains("learner = \"mappo\""));
            let zero = if mappo { "mappo-train.iterations=0" } else { "train.episodes=0" };
            let o = chrono(&["train", "--config", p.to_str().unwrap(), "--set", zero, "--out", "/nonexistent/x"]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(&format!("--set {zero}: must be at least 1")), "{}: {err}", p.display());
            n += 1;
        }
    }
    assert!(n >= 1);
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chrono")).args(args).current_dir(dir).output().expect("run chrono")
}

const TINY_META: &str = include_str!("data/tiny-meta.toml");

/// META and DR pre-train through the real binary, and `chrono eval --task 5` right after picks
/// the newest training run, fine-tunes it and writes eval-task5.csv.
#[test]
fn pretrain_then_eval_end_to_end() {
    let work = tmp("e2e");
    std::fs::create_dir_all(&work).unwrap();
    let w = |a: &[&str]| {
        let o = run_in(&work, a);
        assert!(o.status.success(), "{a:?}: {}", String::from_utf8_lossy(&o.stderr));
        o
    };
    // No training run yet: a clear message, exit 2.
    let o = run_in(&work, &["eval", "--task", "5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("train first"));

    write(&work.join("meta.toml"), TINY_META);
    write(&work.join("dr.toml"), &TINY_META.replace("kind = \"meta\"", "kind = \"dr\""));
    w(&["train", "--config", "dr.toml", "--seed", "1"]);
    std::thread::sleep(std::time::Duration::from_millis(20));
    w(&["train", "--config", "meta.toml", "--seed", "1"]);
    let runs: Vec<_> = std::fs::read_dir(work.join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(runs.len(), 2);
    for r in &runs {
        let csv = std::fs::read_to_string(r.join("train.csv")).unwrap();
        assert!(csv.starts_with("epoch,env_steps,updates"), "{csv}");
        assert_eq!(csv.lines().count(), 1 + 3, "rows at epochs 0, 3, 6");
        assert!(csv.lines().last().unwrap().starts_with("6,450,"), "6 epochs x 3 tasks x 25 steps: {csv}");
    }
    let o = w(&["eval", "--task", "5", "--episodes", "4", "--eval-every", "2", "--seed", "2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("using the newest training run") && err.contains("meta__s1"), "{err}");
    let out = String::from_utf8_lossy(&o.stdout);
    let csv_path = out.split("; ").last().unwrap().trim();
    let csv = std::fs::read_to_string(work.join(csv_path)).unwrap();
    let eps: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(eps, ["0", "2", "4"], "{csv}");
    assert!(csv_path.ends_with("eval-task5.csv"));

    // RANDOM baseline, and a policy rollout of the fine-tuned checkpoint.
    let random = "eval --task 4 --init random --episodes 2 --eval-every 1 --config meta.toml";
    let o = w(&random.split(' ').collect::<Vec<_>>());
    // The baseline and the uniform-random-actions reference never share the bare word "random".
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(out.starts_with("fine-tuned random weights (the RANDOM baseline) on task 4"), "{out}");
    assert!(err.contains(", random actions -") && !err.contains(", random -"), "{err}");
    let ck = runs.iter().find(|r| r.to_string_lossy().contains("meta")).unwrap().join("checkpoint.safetensors");
    let o = w(&["rollout", "--task", "4", "--seed", "1", "--policy", ck.to_str().unwrap(), "--out", "t.csv"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("mean team return"));

    // Fine-tuning-only values ([finetune]) reach the learner of chrono eval, and its run config.
    let ft = work.join("ft");
    let ck_s = ck.to_str().unwrap();
    let ft_s = ft.to_str().unwrap();
    let (a, r) = ("finetune.actor-lr=1e-4", "finetune.reward=team");
    w(&["eval", "--task", "4", "--checkpoint", ck_s, "--episodes", "2", "--set", a, "--set", r, "--out", ft_s]);
    let run_cfg: toml::Table = std::fs::read_to_string(ft.join("config.toml")).unwrap().parse().unwrap();
    assert_eq!(run_cfg["maddpg"]["actor-lr"].as_float(), Some(1e-4), "{run_cfg}");
    // The critic rate not given: the default fine-tuning's (chrono_meta::finetune::DEFAULT_CRITIC_LR).
    assert_eq!(run_cfg["maddpg"]["critic-lr"].as_float(), Some(3e-3), "{run_cfg}");
    assert_eq!(run_cfg["schedule"]["reward"].as_str(), Some("team"), "{run_cfg}");
    let o = run_in(&work, &["eval", "--task", "4", "--checkpoint", ck_s, "--set", "finetune.critic-lr=-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("finetune.critic-lr"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // A checkpoint of the wrong shape: the user's input (exit 2), the file and the tensor named.
    let o = run_in(&work, &["eval", "--task", "4", "--checkpoint", ck.to_str().unwrap(), "--set", "maddpg.hidden=32"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("checkpoint.safetensors") && err.contains("actor.fc1"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // A task outside the catalogue: exit 2.
    let o = run_in(&work, &["eval", "--task", "6", "--checkpoint", ck.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--task 6: must be between 0 and 5"));
    // A truncated checkpoint: the user's input (exit 2), no panic.
    let bytes = std::fs::read(&ck).unwrap();
    let cut = work.join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = run_in(&work, &["eval", "--task", "4", "--checkpoint", cut.to_str().unwrap(), "--config", "meta.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cut.safetensors") && !err.contains("panicked"), "{err}");
}
