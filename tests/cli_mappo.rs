//! The real `chrono train` / `chrono eval` binary with `run.learner = "mappo"` on tiny configs:
//! the run directory, stopping and resuming bit for bit, fine-tuning, META / DR pre-training
//! and fine-tuning its checkpoint, and the bad input that mixes the two learners (exit 2, the
//! key or file named, nothing written).
use std::path::{Path, PathBuf};

#[path = "common/runs.rs"]
mod runs;
use runs::{assert_same_run, chrono, ok, s, write};

fn tmp(name: &str) -> PathBuf {
    runs::tmp("mappo", name)
}

/// Six iterations of 16 worlds with 16-unit networks: a fraction of a second.
const TINY: &str = r#"
[run]
learner = "mappo"
seed = 3
[tasks]
task = 4
[mappo]
envs = 16
hidden = 16
[mappo-train]
iterations = 6
eval-every = 2
checkpoint-every = 2
[mappo-finetune]
iterations = 4
eval-every = 1
checkpoint-every = 2
[eval]
episodes = 10
"#;

/// META pre-training: 4 epochs of 3 tasks x 2 iterations of 8 worlds, 16-unit networks.
const TINY_META: &str = r#"
[run]
learner = "mappo"
kind = "meta"
seed = 3
[pretrain]
epochs = 4
eval-every = 2
checkpoint-every = 2
[mappo]
envs = 8
hidden = 16
[mappo-pretrain]
iterations = 2
[mappo-finetune]
iterations = 2
eval-every = 1
checkpoint-every = 1
[eval]
episodes = 5
"#;

const TINY_MADDPG: &str = r#"
[run]
seed = 3
[tasks]
task = 4
[train]
episodes = 4
eval-every = 2
[schedule]
warmup = 64
[eval]
episodes = 5
[maddpg]
batch-size = 32
hidden = 16
"#;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `chrono ARGS` must fail with exit 2, one line on stderr containing every one of `needles`,
/// and leave `out` unwritten.
fn refused(args: &[&str], out: &Path, needles: &[&str]) {
    let o = chrono(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "chrono {args:?}: {e}");
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    for n in needles {
        assert!(e.contains(n), "chrono {args:?}: {e:?} should contain {n:?}");
    }
    assert!(!out.exists(), "chrono {args:?} wrote {}", out.display());
}

#[test]
fn a_mappo_run_writes_its_outputs_and_resumes_bit_for_bit() {
    let cfg = tmp("cfg").join("tiny.toml");
    write(&cfg, TINY);
    let (whole, cut) = (tmp("whole"), tmp("cut"));
    let o = ok(&["train", "--config", s(&cfg), "--out", s(&whole)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("6 iterations, 2400 env steps, 96 updates"), "{out}");
    assert!(out.contains("scripted controller"), "{out}");
    let csv = std::fs::read_to_string(whole.join("train.csv")).unwrap();
    let firsts: Vec<&str> = csv.lines().map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(firsts, ["iteration", "0", "2", "4", "6"], "{csv}");
    let resolved = std::fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(resolved.contains("learner = \"mappo\"") && resolved.contains("[mappo]"), "{resolved}");
    for foreign in ["[maddpg]", "[schedule]", "[train]", "[finetune]", "[pretrain]"] {
        assert!(!resolved.contains(foreign), "{foreign} in a MAPPO run's config:\n{resolved}");
    }
    let refs = std::fs::read_to_string(whole.join("references.csv")).unwrap();
    assert!(refs.lines().any(|l| l.starts_with("scripted,")), "{refs}");
    assert!(!whole.join("state").exists(), "a finished run keeps no states");

    // Stopped after iteration 3 (between two evaluations), then resumed: the same run.
    let o = chrono(&["train", "--config", s(&cfg), "--out", s(&cut), "--stop-after", "3"]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(cut.join("state/state-0000000003/worlds.bin").is_file(), "{}", stderr(&o));
    assert!(!cut.join("checkpoint.safetensors").exists());
    ok(&["train", "--resume", s(&cut)]);
    assert_same_run(&whole, &cut, "train.csv");

    // Fine-tuning the checkpoint on task 5, whole and stopped after iteration 1.
    let (ft, ft_cut) = (tmp("ft"), tmp("ft-cut"));
    let ck = whole.join("checkpoint.safetensors");
    let o = ok(&["eval", "--task", "5", "--checkpoint", s(&ck), "--out", s(&ft)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("for 4 iterations (1600 env steps") && out.contains("start "), "{out}");
    let curve = std::fs::read_to_string(ft.join("eval-task5.csv")).unwrap();
    assert_eq!(curve.lines().count(), 6, "rows at 0..=4: {curve}");
    assert!(curve.starts_with("iteration,env_steps"), "{curve}");
    // Restarting the exploration (log-std) leaves the start's mean action, so its zero-shot
    // row, as it was, and changes what the fine-tuning learns.
    let wide = tmp("ft-wide");
    ok(&["eval", "--task", "5", "--checkpoint", s(&ck), "--set", "mappo-finetune.log-std=0", "--out", s(&wide)]);
    let wide_curve = std::fs::read_to_string(wide.join("eval-task5.csv")).unwrap();
    let row = |c: &str, i: usize| c.lines().nth(i).unwrap().split(',').nth(4).unwrap().to_string();
    assert_eq!(row(&wide_curve, 1), row(&curve, 1), "zero-shot rows:\n{wide_curve}\n{curve}");
    assert_ne!(row(&wide_curve, 5), row(&curve, 5), "last rows:\n{wide_curve}\n{curve}");
    let _ = std::fs::remove_dir_all(&wide);
    let o = chrono(&["eval", "--task", "5", "--checkpoint", s(&ck), "--out", s(&ft_cut), "--stop-after", "1"]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    ok(&["eval", "--resume", s(&ft_cut)]);
    assert_same_run(&ft, &ft_cut, "eval-task5.csv");

    // The checkpoint plays in `chrono rollout` (the shared actor at its mean): the same trace
    // twice, actions in the unit box and not all zero; another number of agents is refused.
    let trace = |name: &str| {
        let path = whole.join(name);
        let o =
            ok(&["rollout", "--task", "4", "--seed", "3", "--episodes", "2", "--policy", s(&ck), "--out", s(&path)]);
        assert!(String::from_utf8_lossy(&o.stdout).contains("mean team return"), "{}", stderr(&o));
        std::fs::read_to_string(path).unwrap()
    };
    let (t1, t2) = (trace("t1.csv"), trace("t2.csv"));
    assert_eq!(t1, t2, "a MAPPO rollout is deterministic");
    let actions: Vec<f64> = t1
        .lines()
        .skip(1)
        .filter(|l| l.contains(",agent"))
        .flat_map(|l| l.split(',').skip(7).take(2).filter_map(|v| v.parse().ok()).collect::<Vec<f64>>())
        .collect();
    assert!(actions.len() >= 2 * 3 * 25 * 2, "{} actions in\n{t1}", actions.len());
    assert!(actions.iter().all(|a| a.abs() <= 1.0) && actions.iter().any(|&a| a != 0.0), "{actions:?}");
    let never = tmp("never-rollout");
    refused(
        &[
            "rollout",
            "--task",
            "4",
            "--seed",
            "3",
            "--agents",
            "4",
            "--policy",
            s(&ck),
            "--out",
            s(&never.join("t.csv")),
        ],
        &never,
        &["the checkpoint has 3 agents", "--agents 3"],
    );

    // --init random with a MAPPO config fine-tunes fresh weights.
    let rnd = tmp("random");
    ok(&["eval", "--task", "5", "--init", "random", "--config", s(&cfg), "--out", s(&rnd)]);
    assert!(rnd.join("checkpoint.safetensors").is_file());

    // The MAPPO checkpoint handed to a MADDPG fine-tuning is refused, naming both.
    let maddpg_cfg = tmp("cfg-maddpg").join("tiny.toml");
    write(&maddpg_cfg, TINY_MADDPG);
    let never = tmp("never-1");
    refused(
        &["eval", "--task", "5", "--checkpoint", s(&ck), "--config", s(&maddpg_cfg), "--out", s(&never)],
        &never,
        &["--checkpoint", "a MAPPO checkpoint", "this run's learner is MADDPG"],
    );

    // And a MADDPG checkpoint handed to a MAPPO fine-tuning.
    let m = tmp("maddpg");
    ok(&["train", "--config", s(&maddpg_cfg), "--out", s(&m)]);
    refused(
        &[
            "eval",
            "--task",
            "5",
            "--checkpoint",
            s(&m.join("checkpoint.safetensors")),
            "--config",
            s(&cfg),
            "--out",
            s(&never),
        ],
        &never,
        &["a MADDPG checkpoint", "this run's learner is MAPPO"],
    );
    for d in [whole, cut, ft, ft_cut, rnd, m, cfg.parent().unwrap().into(), maddpg_cfg.parent().unwrap().into()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn input_that_mixes_the_learners_is_refused_naming_the_key() {
    let dir = tmp("bad");
    let never = dir.join("never");
    let cfg = |name: &str, text: &str| {
        let p = dir.join(name);
        write(&p, text);
        p
    };
    let train = |p: &Path, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["train", "--config", s(p), "--out", s(&never)].map(String::from).to_vec();
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let run = |v: Vec<String>, needles: &[&str]| {
        let a: Vec<&str> = v.iter().map(String::as_str).collect();
        refused(&a, &never, needles);
    };
    let typo = cfg("typo.toml", &TINY.replace("learner = \"mappo\"", "learner = \"mapo\""));
    run(train(&typo, &[]), &["typo.toml:3", "unknown variant `mapo`", "(did you mean `mappo`?)"]);
    let mixed = cfg("mixed.toml", &format!("{TINY}[maddpg]\nhidden = 8\n"));
    run(
        train(&mixed, &[]),
        &["mixed.toml:20", "[maddpg] is a section of the maddpg learner", "run.learner is \"mappo\""],
    );
    let tiny = cfg("tiny.toml", TINY);
    run(
        train(&tiny, &["--set", "schedule.warmup=5"]),
        &["--set schedule.warmup=5", "[schedule] is a section of the maddpg"],
    );
    let maddpg = cfg("maddpg.toml", TINY_MADDPG);
    run(
        train(&maddpg, &["--set", "mappo.envs=8"]),
        &["--set mappo.envs=8", "[mappo] is a section of the mappo learner"],
    );
    run(
        train(&maddpg, &["--set", "run.learner=mappo"]),
        &["maddpg.toml:", "[train] is a section of the maddpg learner"],
    );
    run(train(&tiny, &["--episodes", "3"]), &["--episodes 3: sets train.episodes, a key of the maddpg learner"]);
    run(
        train(&tiny, &["--set", "mappo.rollout-steps=30"]),
        &["--set mappo.rollout-steps=30", "must be a multiple of env.episode-len (25)"],
    );
    run(train(&tiny, &["--set", "mappo.clip=0"]), &["--set mappo.clip=0", "must be in (0, 1)"]);
    run(
        train(&tiny, &["--set", "run.kind=meta", "--set", "mappo-pretrain.iterations=0"]),
        &["--set mappo-pretrain.iterations=0", "must be between 1 and 10000"],
    );
    run(
        train(&tiny, &["--set", "run.kind=dr", "--set", "pretrain.inner-episodes=2"]),
        &["--set pretrain.inner-episodes=2", "mappo-pretrain.iterations"],
    );
    let meta_in_maddpg = cfg("maddpg-meta.toml", &format!("{TINY_MADDPG}[mappo-pretrain]\niterations = 2\n"));
    run(
        train(&meta_in_maddpg, &["--set", "run.kind=meta"]),
        &["maddpg-meta.toml:16", "[mappo-pretrain] is a section of the mappo learner", "run.learner is \"maddpg\""],
    );
    let ev = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["eval", "--task", "5", "--init", "random", "--config", s(&tiny), "--out", s(&never)]
            .map(String::from)
            .to_vec();
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    run(ev(&["--episodes", "3"]), &["--episodes 3: sets finetune.episodes", "[mappo-finetune]"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// MAPPO takes every observation option (its batched world steps as a single world does): a
/// run with the inferred order and the goal direction trains, its checkpoint reads the longer
/// observation, and it fine-tunes and plays under the run's config.
#[test]
fn a_mappo_run_takes_every_observation_option() {
    let dir = tmp("options");
    let tiny = dir.join("tiny.toml");
    runs::write(&tiny, &format!("{TINY}[env]\nbeta = 3.0\ncontext = \"inferred\"\ngoal-direction = true\n"));
    let out = dir.join("run");
    let o = runs::chrono(&["train", "--config", s(&tiny), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ck = out.join("checkpoint.safetensors");
    let o = runs::chrono(&["eval", "--task", "5", "--checkpoint", s(&ck), "--out", s(&dir.join("ft"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = runs::chrono(&[
        "rollout",
        "--task",
        "5",
        "--seed",
        "1",
        "--episodes",
        "2",
        "--beta",
        "3",
        "--context",
        "inferred",
        "--goal-direction",
        "--policy",
        s(&ck),
        "--out",
        s(&dir.join("t.csv")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// META and DR pre-training with MAPPO: the run directory (rows every `pretrain.eval-every`
/// epochs, the training tasks' references), a META run stopped and resumed is the same run bit
/// for bit, and `chrono eval` fine-tunes its checkpoint with the run's config.
#[test]
fn a_mappo_pretraining_resumes_bit_for_bit_and_its_checkpoint_fine_tunes() {
    let cfg = tmp("pre-cfg").join("meta.toml");
    write(&cfg, TINY_META);
    let (whole, cut) = (tmp("pre-whole"), tmp("pre-cut"));
    let o = ok(&["train", "--config", s(&cfg), "--out", s(&whole)]);
    let out = String::from_utf8_lossy(&o.stdout);
    // 4 epochs x 3 tasks x 2 iterations x 8 worlds x 25 steps; 4 x 4 minibatch updates an iteration.
    assert!(out.starts_with("4 epochs, 4800 env steps, 384 updates"), "{out}");
    let csv = std::fs::read_to_string(whole.join("train.csv")).unwrap();
    let firsts: Vec<&str> = csv.lines().map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(firsts, ["epoch", "0", "2", "4"], "{csv}");
    assert!(csv.lines().skip(1).all(|l| l.ends_with(",20")), "5 episodes of each of 4 training tasks: {csv}");
    let resolved = std::fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(resolved.contains("[pretrain]") && resolved.contains("[mappo-pretrain]"), "{resolved}");

    let o = chrono(&["train", "--config", s(&cfg), "--out", s(&cut), "--stop-after", "3"]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let state = cut.join("state/state-0000000003");
    for f in ["theta.safetensors", "learner-3.safetensors", "worlds-3.bin"] {
        assert!(state.join(f).is_file(), "{f}: {}", stderr(&o));
    }
    ok(&["train", "--resume", s(&cut)]);
    assert_same_run(&whole, &cut, "train.csv");

    // DR: one learner, the same budget.
    let dr = tmp("pre-dr");
    let o = ok(&["train", "--config", s(&cfg), "--set", "run.kind=dr", "--out", s(&dr)]);
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("4 epochs, 4800 env steps, 384 updates"));
    assert!(!dr.join("state").exists(), "a finished run keeps no states");

    // Fine-tuning the META checkpoint on a held-out task, with the pre-training's config.
    let ft = tmp("pre-ft");
    let ck = whole.join("checkpoint.safetensors");
    let o = ok(&["eval", "--task", "5", "--checkpoint", s(&ck), "--config", s(&cfg), "--out", s(&ft)]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("for 2 iterations (400 env steps") && out.contains("start "), "{out}");
    let curve = std::fs::read_to_string(ft.join("eval-task5.csv")).unwrap();
    assert_eq!(curve.lines().count(), 4, "rows at 0..=2: {curve}");
    assert!(ft.join("checkpoint.safetensors").is_file());
    // Without --config, the checkpoint's own run config.toml.
    let own = tmp("pre-ft-own");
    let o = ok(&["eval", "--task", "4", "--checkpoint", s(&dr.join("checkpoint.safetensors")), "--out", s(&own)]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("for 2 iterations (400 env steps"));
    for d in [whole, cut, dr, ft, own, cfg.parent().unwrap().into()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A run with both normalizations: its config.toml keeps the keys, it resumes bit for bit (the
/// statistics are in the saved state), its checkpoint fine-tunes (the statistics carried) and
/// plays without its config; a checkpoint without statistics is refused by a config that asks
/// for them (one line naming the file and the key, exit 2), bad values are refused naming the
/// key, and META refuses the keys it cannot carry.
#[test]
fn a_normalized_mappo_run_resumes_bit_for_bit_and_its_statistics_must_match() {
    let dir = tmp("norm");
    let cfg = dir.join("tiny.toml");
    write(&cfg, &TINY.replace("hidden = 16", "hidden = 16\nobs-norm = true\nvalue-norm = \"popart\""));
    let (whole, cut, plain) = (dir.join("whole"), dir.join("cut"), dir.join("plain"));
    ok(&["train", "--config", s(&cfg), "--out", s(&whole)]);
    let resolved = std::fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(resolved.contains("obs-norm = true") && resolved.contains("value-norm = \"popart\""), "{resolved}");
    let o = chrono(&["train", "--config", s(&cfg), "--out", s(&cut), "--stop-after", "3"]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    ok(&["train", "--resume", s(&cut)]);
    assert_same_run(&whole, &cut, "train.csv");
    let ck = whole.join("checkpoint.safetensors");
    let ft = dir.join("ft");
    ok(&["eval", "--task", "5", "--checkpoint", s(&ck), "--out", s(&ft)]);
    assert!(ft.join("checkpoint.safetensors").is_file());
    let trace = dir.join("t.csv");
    ok(&["rollout", "--task", "4", "--seed", "3", "--episodes", "1", "--policy", s(&ck), "--out", s(&trace)]);

    let plain_cfg = dir.join("plain.toml");
    write(&plain_cfg, TINY);
    ok(&["train", "--config", s(&plain_cfg), "--out", s(&plain)]);
    let old = plain.join("checkpoint.safetensors");
    let never = dir.join("never");
    let ev = |ck: &Path, set: &str| {
        ["eval", "--task", "5", "--checkpoint", s(ck), "--config", s(&plain_cfg), "--set", set, "--out", s(&never)]
            .map(String::from)
    };
    let args = ev(&old, "mappo.obs-norm=true");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, &never, &[s(&old), "no obs-norm statistics", "mappo.obs-norm"]);
    let args = ev(&ck, "mappo.value-norm=popart");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, &never, &[s(&ck), "trained with mappo.obs-norm"]);
    let train = |extra: &[&str]| -> Vec<String> {
        let mut a = vec!["train", "--config", s(&plain_cfg), "--out", s(&never)];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect()
    };
    for (extra, needles) in [
        (vec!["--set", "mappo.obs-clip=0"], vec!["--set mappo.obs-clip=0", "must be in (0, 1e6]"]),
        (vec!["--set", "mappo.value-norm=pop"], vec!["mappo.value-norm", "pop"]),
        (vec!["--set", "mappo.obs-norm=3"], vec!["mappo.obs-norm"]),
        (
            vec!["--set", "run.kind=meta", "--set", "mappo.obs-norm=true"],
            vec!["--set mappo.obs-norm=true", "not built for run.kind = \"meta\""],
        ),
    ] {
        let a = train(&extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        refused(&a, &never, &needles);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
