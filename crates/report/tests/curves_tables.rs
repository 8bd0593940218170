//! Reading run CSVs (and their errors), averaging seeds, and the tables built from them.

use chrono_report::curves::{aggregate, read_curves, Curve, HEADER};
use chrono_report::stats;
use chrono_report::*;
use std::path::{Path, PathBuf};

/// A fine-tuning CSV like the runs write: episodes 0, 5, ..., `last`, 25 env steps per episode.
fn finetune_csv(last: u64, f: impl Fn(u64) -> f64) -> String {
    let mut s = format!("{HEADER}\n");
    for ep in (0..=last).step_by(5) {
        s.push_str(&format!("{ep},{},{},{:.3},{:?},1.5,3.0,10\n", 25 * ep, 10 * ep, 0.01 * ep as f64, f(ep)));
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn curve(text: &str, name: &str) -> Curve {
    Curve::parse(text.as_bytes(), name).unwrap()
}

/// Seeds of a method: the return climbs from `start` to `end` over 400 episodes, seed offsets.
fn method(name: &str, start: f64, end: f64, offsets: &[f64]) -> MethodRuns {
    let seeds = offsets
        .iter()
        .enumerate()
        .map(|(i, o)| {
            curve(&finetune_csv(400, |ep| start + (end - start) * ep as f64 / 400.0 + o), &format!("{name}-s{i}.csv"))
        })
        .collect();
    MethodRuns { method: name.into(), seeds }
}

#[test]
fn reads_files_and_averages_seeds_with_a_t_band() {
    let dir = tempfile::tempdir().unwrap();
    let offsets = [-2.0, -1.0, 0.0, 1.5, 3.0];
    let paths: Vec<_> = offsets
        .iter()
        .enumerate()
        .map(|(i, o)| write(dir.path(), &format!("s{i}.csv"), &finetune_csv(400, |ep| -50.0 + 0.02 * ep as f64 + o)))
        .collect();
    let curves = read_curves(&paths).unwrap();
    assert_eq!(curves[0].rows.len(), 81);
    let band = aggregate(&curves).unwrap();
    assert_eq!(band.n_seeds, 5);
    assert_eq!(band.env_steps[80], 10_000);
    assert_eq!(band.x[80], 400);
    let at0: Vec<f64> = offsets.iter().map(|o| -50.0 + o).collect();
    assert!((band.mean[0] - stats::mean(&at0).unwrap()).abs() < 1e-12);
    let ci = band.ci95.as_ref().unwrap();
    assert!((ci[0] - stats::t_ci95(&at0).unwrap()).abs() < 1e-12);
    // t_{0.975,4} * s / sqrt(5), not 1.96 * s / sqrt(5).
    let s = stats::sample_std(&at0).unwrap();
    assert!((ci[0] - 2.7764451051977987 * s / 5f64.sqrt()).abs() < 1e-12);
}

#[test]
fn pretraining_curves_use_epoch() {
    let text = "epoch,env_steps,updates,wall_s,mean_return,ci95,std,n\n0,0,0,0.0,-80.5,2.0,4.0,20\n25,1875,100,1.0,-60.25,2.0,4.0,20\n";
    let c = curve(text, "train.csv");
    assert_eq!(c.first_column, "epoch");
    assert_eq!(c.xs(chrono_report::XAxis::First), vec![0.0, 25.0]);
    assert_eq!(c.xs(chrono_report::XAxis::EnvSteps), vec![0.0, 1875.0]);
}

#[test]
fn missing_file_names_the_file() {
    let err = Curve::read("/nonexistent/eval-task4.csv").unwrap_err();
    assert!(matches!(err, Error::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/eval-task4.csv"), "{err}");
}

#[test]
fn bad_header_says_what_was_expected() {
    let err =
        Curve::parse("step,env_steps,updates,wall_s,mean_return,ci95,std,n\n0,0,0,0,0,0,0,1\n".as_bytes(), "x.csv")
            .unwrap_err();
    assert!(matches!(err, Error::BadHeader { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("x.csv") && msg.contains("step,env_steps") && msg.contains("{episode|epoch|iteration}"),
        "{msg}"
    );
    // A missing column is a bad header too.
    let err = Curve::parse("episode,env_steps,mean_return\n0,0,1\n".as_bytes(), "y.csv").unwrap_err();
    assert!(matches!(err, Error::BadHeader { .. }), "{err:?}");
}

#[test]
fn non_numeric_field_names_file_line_and_column() {
    let text = format!("{HEADER}\n0,0,0,0.1,-100.0,3.0,5.0,10\n5,125,10,0.2,oops,3.0,5.0,10\n");
    let err = Curve::parse(text.as_bytes(), "runs/a/eval-task4.csv").unwrap_err();
    match &err {
        Error::NotANumber { line, column, value, .. } => {
            assert_eq!((*line, column.as_str(), value.as_str()), (3, "mean_return", "oops"));
        }
        other => panic!("{other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("runs/a/eval-task4.csv") && msg.contains("line 3"), "{msg}");
    // NaN is not a number we accept either, nor a fractional episode.
    let text = format!("{HEADER}\n0,0,0,0.1,NaN,3.0,5.0,10\n");
    assert!(matches!(Curve::parse(text.as_bytes(), "n.csv"), Err(Error::NotANumber { line: 2, .. })));
    let text = format!("{HEADER}\n0.5,0,0,0.1,-1.0,3.0,5.0,10\n");
    assert!(matches!(Curve::parse(text.as_bytes(), "f.csv"), Err(Error::NotANumber { line: 2, .. })));
}

#[test]
fn ragged_row_and_empty_file_are_errors() {
    let text = format!("{HEADER}\n0,0,0,0.1,-100.0,3.0\n");
    assert!(matches!(Curve::parse(text.as_bytes(), "r.csv"), Err(Error::Csv { line: 2, .. })));
    assert!(matches!(Curve::parse(format!("{HEADER}\n").as_bytes(), "e.csv"), Err(Error::EmptyCurve { .. })));
}

#[test]
fn mismatched_grids_are_refused() {
    let full = curve(&finetune_csv(400, |_| -40.0), "full.csv");
    // An interrupted run: fewer rows.
    let short = curve(&finetune_csv(200, |_| -41.0), "short.csv");
    let err = aggregate(&[full.clone(), short]).unwrap_err();
    assert!(matches!(err, Error::GridMismatch { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("full.csv") && msg.contains("short.csv") && msg.contains("81 rows vs 41 rows"), "{msg}");
    // Same length, different evaluation points.
    let shifted = finetune_csv(400, |_| -41.0).replace("\n5,125,", "\n6,150,");
    let err = aggregate(&[full.clone(), curve(&shifted, "shifted.csv")]).unwrap_err();
    assert!(err.to_string().contains("row 2"), "{err}");
    // Episode vs epoch.
    let epoch = finetune_csv(400, |_| -41.0).replacen("episode", "epoch", 1);
    assert!(matches!(aggregate(&[full, curve(&epoch, "e.csv")]), Err(Error::GridMismatch { .. })));
}

fn paper_like_tasks() -> Vec<TaskRuns> {
    let off = [-2.0, -1.0, 0.0, 1.0, 2.5];
    [4, 5]
        .into_iter()
        .map(|task| TaskRuns {
            task,
            methods: vec![
                method("META", -44.0, -37.0, &off),
                method("DR", -45.0, -52.0, &off.map(|o| 1.5 * o)),
                method("RANDOM", -121.0, -43.0, &off),
            ],
            references: vec![
                ReferenceRow { policy: "scripted".into(), mean: -22.6, ci95: 2.2, std: 7.0, n: 40 },
                ReferenceRow { policy: "zero".into(), mean: -94.0, ci95: 5.0, std: 16.0, n: 40 },
            ],
        })
        .collect()
}

#[test]
fn table_numbers_are_the_seed_statistics() {
    let tasks = paper_like_tasks();
    let spec = TableSpec { bootstrap_reps: 2000, ..TableSpec::default() };
    let t = compute_table(&tasks[0], &spec).unwrap();
    assert_eq!(t.rows.len(), 3);
    let meta = &t.rows[0];
    assert_eq!(meta.cells.iter().map(|c| c.step).collect::<Vec<_>>(), PAPER_STEPS.to_vec());
    // At 10,000 steps (episode 400) META's seeds are -37 + offsets.
    let at: Vec<f64> = [-2.0, -1.0, 0.0, 1.0, 2.5].iter().map(|o| -37.0 + o).collect();
    let last = meta.cells[4].summary;
    assert!((last.mean - stats::mean(&at).unwrap()).abs() < 1e-9);
    assert!((last.ci95 - stats::t_ci95(&at).unwrap()).abs() < 1e-9);
    assert_eq!(meta.cells[4].paper, Some((-37.32, 1.85)));
    assert_eq!(meta.iqm.point, stats::iqm(&at).unwrap());
    let w = t.comparison.as_ref().unwrap().result.as_ref().unwrap();
    let want = stats::welch_t_test(&at, &values_at(&tasks[0].methods[1], 10_000).unwrap()).unwrap();
    assert_eq!(*w, want);
    assert!(w.t > 0.0, "META is better than DR in this data");
}

#[test]
fn tables_md_has_the_paper_layout() {
    let spec = TableSpec { bootstrap_reps: 2000, bootstrap_seed: 11, ..TableSpec::default() };
    let md = render_tables(&paper_like_tasks(), &spec).unwrap();
    for needle in [
        "## Table 1: fine-tuning on task 4 (the paper's task 1)",
        "## Table 2: fine-tuning on task 5 (the paper's task 2)",
        "| Policy | 0 steps | paper | 2,000 steps | paper | 4,000 steps | paper | 6,000 steps | paper | 10,000 steps | paper |",
        "Student t, df = seeds - 1; n = 5 seeds per method",
        "-44.21 ± 2.86",
        "-37.32 ± 1.85",
        "-52.22 ± 4.12",
        "-121.32 ± 3.54",
        "-43.32 ± 2.66",
        "-43.78 ± 2.81",
        "-38.18 ± 2.05",
        "-50.28 ± 2.88",
        "-122.00 ± 6.68",
        "-44.38 ± 3.48",
        "Welch's t-test, META vs DR at 10,000 steps (two-sided): t = ",
        "Interquartile mean at 10,000 steps",
        "| scripted controller (knows the order) | -22.60 ± 2.20 | 40 |",
        "| stand still (zero action) | -94.00 ± 5.00 | 40 |",
        "## All test tasks",
    ] {
        assert!(md.contains(needle), "missing `{needle}` in\n{md}");
    }
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| META |")).collect();
    // Table 1, its IQM table, its adaptation table, the same for Table 2, the all-task IQM.
    assert_eq!(rows.len(), 7, "{md}");
    assert!(md.contains("| Policy | start | lowest (at step) | dip | end | gain | seeds up | wall s |"), "{md}");
    // Our META at 0 steps: mean of -44 + offsets = -43.9, then the paper's cell beside it.
    assert!(rows[0].starts_with("| META | -43.90 ± "), "{}", rows[0]);
    // Same input and seed, same document; the bootstrap seed is in the text.
    assert_eq!(md, render_tables(&paper_like_tasks(), &spec).unwrap());
    assert!(md.contains("bootstrap seed 11"));
}

#[test]
fn with_random_and_planner_references_cells_carry_the_normalized_score() {
    let mut tasks = paper_like_tasks();
    // No planner row (an older run): raw returns only.
    let spec = TableSpec { bootstrap_reps: 200, ..TableSpec::default() };
    let t = compute_table(&tasks[0], &spec).unwrap();
    assert!(t.rows[0].cells.iter().all(|c| c.normalized.is_none()));
    tasks[0].references.push(ReferenceRow { policy: "random".into(), mean: -120.0, ci95: 3.0, std: 9.0, n: 40 });
    tasks[0].references.push(ReferenceRow { policy: "planner".into(), mean: -20.0, ci95: 2.0, std: 6.0, n: 40 });
    assert_eq!(score_ends(&tasks[0].references), Some((-120.0, -20.0)));
    let t = compute_table(&tasks[0], &spec).unwrap();
    // META at 10,000 steps: mean -36.9, (-36.9 + 120) / 100 = 0.831.
    let c = t.rows[0].cells[4];
    assert!((c.normalized.unwrap() - normalized_score(c.summary.mean, (-120.0, -20.0))).abs() < 1e-12);
    assert!((c.normalized.unwrap() - 0.831).abs() < 1e-9, "{c:?}");
    let md = render_table(&t, &spec).unwrap();
    assert!(md.contains("normalized score (R - random) / (planner - random)"), "{md}");
    let meta = md.lines().find(|l| l.starts_with("| META |")).unwrap();
    assert!(meta.contains(" (0.83) |"), "{meta}");
    assert!(md.contains("| planner (knows the order and the dynamics) | -20.00 ± 2.00 | 40 |"), "{md}");
    // A planner at or below random gives no score (it would divide by zero or flip the sign).
    tasks[0].references[3].mean = -120.0;
    assert_eq!(score_ends(&tasks[0].references), None);
}

#[test]
fn a_step_off_the_grid_is_an_error_naming_method_and_grid() {
    let mut tasks = paper_like_tasks();
    // A tiny config: only 40 episodes of fine-tuning.
    tasks[0].methods[1].seeds = (0..5).map(|i| curve(&finetune_csv(40, |_| -50.0), &format!("dr{i}.csv"))).collect();
    let err = compute_table(&tasks[0], &TableSpec::default()).unwrap_err();
    assert!(matches!(err, Error::MissingStep { step: 2000, .. }), "{err:?}");
    assert!(err.to_string().contains("DR") && err.to_string().contains("episode 0..40"), "{err}");
    // With steps that exist it works, and the paper column shows only where the paper has a number.
    let spec = TableSpec { steps: vec![0, 500, 1000], bootstrap_reps: 200, ..TableSpec::default() };
    let mut small = tasks[0].clone();
    small.methods = vec![tasks[0].methods[1].clone()];
    let md = render_table(&compute_table(&small, &spec).unwrap(), &spec).unwrap();
    assert!(md.contains("| DR | -50.00 ± 0.00 | -45.01 ± 2.08 | -50.00 ± 0.00 | — |"), "{md}");
    // Welch is reported as not computed, not as an error.
    assert!(md.contains("Welch's t-test, META vs DR: not computed"), "{md}");
}

#[test]
fn single_seed_and_constant_samples_do_not_fail_the_table() {
    let one = TaskRuns {
        task: 9,
        methods: vec![method("META", -44.0, -37.0, &[0.0]), method("DR", -45.0, -52.0, &[0.0])],
        references: vec![],
    };
    let spec = TableSpec { bootstrap_reps: 100, ..TableSpec::default() };
    let md = render_table(&compute_table(&one, &spec).unwrap(), &spec).unwrap();
    assert!(md.contains("(1 seed)") && md.contains("not computed ("), "{md}");
    assert!(!md.contains("paper |"), "task 9 has no paper table: {md}");
}

#[test]
fn references_csv_round_trip() {
    let text = "policy,mean_return,ci95,std,n\nzero,-94.0,5.0,16.0,40\nscripted,-22.6,2.2,7.0,40\n";
    let dir = tempfile::tempdir().unwrap();
    let rows = read_references(write(dir.path(), "references.csv", text)).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1], ReferenceRow { policy: "scripted".into(), mean: -22.6, ci95: 2.2, std: 7.0, n: 40 });
    let md = render_reference_rows(&rows);
    assert!(md.contains("| scripted controller (knows the order) | -22.60 ± 2.20 | 40 |"), "{md}");
    let err = parse_references("name,mean\nx,1\n", "bad.csv").unwrap_err();
    assert!(matches!(err, Error::BadHeader { .. }));
    let err = parse_references("policy,mean_return,ci95,std,n\nzero,abc,1,1,1\n", "bad.csv").unwrap_err();
    assert!(matches!(err, Error::NotANumber { line: 2, .. }), "{err:?}");
}

#[test]
#[ignore = "prints a sample tables.md for a human to read"]
fn print_sample_tables_md() {
    println!("{}", render_tables(&paper_like_tasks(), &TableSpec::default()).unwrap());
}

#[test]
fn a_methods_bootstrap_does_not_depend_on_the_other_rows() {
    // Each (task, method) has its own named ChaCha8 stream: adding or removing a row must not move
    // another row's interval.
    let spec = TableSpec { bootstrap_reps: 3000, bootstrap_seed: 2, ..TableSpec::default() };
    let mut full = paper_like_tasks().remove(0);
    // 12 distinct seeds, so the bootstrap distribution is fine-grained enough for a seed to show.
    let offsets: Vec<f64> = (0..12).map(|i| (i as f64 * 1.37).sin() * 3.0).collect();
    full.methods[1] = method("DR", -45.0, -52.0, &offsets);
    let mut alone = full.clone();
    alone.methods.retain(|m| m.method == "DR");
    let a = compute_table(&full, &spec).unwrap();
    let b = compute_table(&alone, &spec).unwrap();
    assert_eq!(a.rows[1].iqm, b.rows[0].iqm);
    // ...while another bootstrap seed does move it.
    let c = compute_table(&alone, &TableSpec { bootstrap_seed: 3, ..spec.clone() }).unwrap();
    assert_ne!(b.rows[0].iqm, c.rows[0].iqm);
}

/// `tables.md` of a fixed input, byte for byte: three tasks (the paper's two, task 4 with random
/// and planner references so its cells carry the normalized score, and a one-seed task without a
/// paper table), so the headings, captions, cells, IQM, Welch, adaptation and reference tables and
/// the all-task IQM are all pinned. Regenerate after a change meant to alter the document:
/// `CHRONO_WRITE_GOLDEN=1 cargo test --release -p chrono-report --test curves_tables`.
#[test]
fn tables_md_matches_the_golden_file() {
    let mut tasks = paper_like_tasks();
    tasks[0].references.push(ReferenceRow { policy: "random".into(), mean: -120.0, ci95: 3.0, std: 9.0, n: 40 });
    tasks[0].references.push(ReferenceRow { policy: "planner".into(), mean: -20.0, ci95: 2.0, std: 6.0, n: 40 });
    tasks.push(TaskRuns {
        task: 9,
        methods: vec![method("META", -44.0, -37.0, &[0.0]), method("DR", -45.0, -52.0, &[0.0])],
        references: vec![],
    });
    let spec = TableSpec { bootstrap_reps: 2000, bootstrap_seed: 5, ..TableSpec::default() };
    let md = render_tables(&tasks, &spec).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tables-golden.md");
    if std::env::var_os("CHRONO_WRITE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &md).unwrap();
    }
    let want = std::fs::read_to_string(&path).expect("tests/data/tables-golden.md (CHRONO_WRITE_GOLDEN=1 writes it)");
    assert!(md == want, "tables.md differs from {}:\n{md}", path.display());
}
