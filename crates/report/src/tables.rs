//! `tables.md`: the paper's Tables 1-2 with our numbers next to theirs.
//!
//! Layout as in Hu et al. 2023, Section 5.2: one table per test task (Table 1 = our task 4, the
//! paper's "task 1"; Table 2 = task 5), rows META, DR, RANDOM, columns at 0, 2,000, 4,000, 6,000 and
//! 10,000 fine-tuning env steps, cells `mean ± 95% CI` over seeds (Student t, df = seeds - 1). The
//! paper's cell sits in a column beside each of ours. Under each table, at the last step: the
//! interquartile mean with rliable's stratified bootstrap 95% interval, and Welch's t-test of META
//! vs DR; and, if given, the reference policies (scripted controller, standing still) on the same
//! evaluation episodes, so a reader sees how good "good" is. When there is more than one task, an
//! IQM over all tasks (stratified by task) closes the document.
//!
//! The API takes the data in memory ([`TaskRuns`]: method -> seeds -> [`Curve`]), so the CLI
//! decides the run-directory layout. [`compute_table`] returns the numbers ([`TaskTable`]) for
//! anyone who wants them without Markdown; [`render_tables`] writes the document.

use crate::curves::{check_same_grid, Curve};
use crate::error::{Error, Result};
use crate::stats::{self, BootstrapCi, Summary, Welch};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::Path;

/// The fine-tuning steps of the paper's table columns (env steps; 25 per episode, so episodes 0,
/// 80, 160, 240, 400).
pub const PAPER_STEPS: [u64; 5] = [0, 2_000, 4_000, 6_000, 10_000];

/// rliable's default number of bootstrap resamples (`get_interval_estimates(reps=50000)`).
pub const RLIABLE_REPS: usize = 50_000;

/// One of the paper's tables, transcribed from Hu et al. 2023 (Applied Sciences 13, 9174).
#[derive(Debug, Clone, Copy)]
pub struct PaperTable {
    /// Our task number (4 or 5: the two test tasks).
    pub task: usize,
    /// "Table 1" / "Table 2".
    pub label: &'static str,
    /// What the paper calls the task.
    pub paper_task: &'static str,
    /// (method, [(mean, ±) at PAPER_STEPS]).
    pub rows: [(&'static str, [(f64, f64); 5]); 3],
}

/// The paper's Tables 1 and 2. The paper says "95% CI" in its figure captions but "average
/// rewards and standard deviations" in the text of Section 5.2; which one its ± is, is not stated.
pub const PAPER_TABLES: [PaperTable; 2] = [
    PaperTable {
        task: 4,
        label: "Table 1",
        paper_task: "task 1",
        rows: [
            ("META", [(-44.21, 2.86), (-49.26, 3.66), (-45.79, 1.20), (-43.13, 2.51), (-37.32, 1.85)]),
            ("DR", [(-45.01, 2.08), (-53.17, 2.76), (-52.08, 2.33), (-52.15, 3.10), (-52.22, 4.12)]),
            ("RANDOM", [(-121.32, 3.54), (-70.35, 3.24), (-58.12, 3.24), (-52.13, 1.78), (-43.32, 2.66)]),
        ],
    },
    PaperTable {
        task: 5,
        label: "Table 2",
        paper_task: "task 2",
        rows: [
            ("META", [(-43.78, 2.81), (-47.44, 3.42), (-47.10, 2.73), (-43.62, 2.59), (-38.18, 2.05)]),
            ("DR", [(-46.04, 4.04), (-55.44, 2.47), (-53.09, 2.32), (-52.09, 2.74), (-50.28, 2.88)]),
            ("RANDOM", [(-122.00, 6.68), (-75.98, 2.98), (-59.56, 3.19), (-52.83, 2.03), (-44.38, 3.48)]),
        ],
    },
];

/// The paper's table for one of our tasks, if it has one.
pub fn paper_table(task: usize) -> Option<&'static PaperTable> {
    PAPER_TABLES.iter().find(|t| t.task == task)
}

/// The paper's `(mean, ±)` for a method at a step on a task, if the paper reports it.
pub fn paper_cell(task: usize, method: &str, step: u64) -> Option<(f64, f64)> {
    let col = PAPER_STEPS.iter().position(|&s| s == step)?;
    let (_, cells) = paper_table(task)?.rows.iter().find(|(m, _)| m.eq_ignore_ascii_case(method))?;
    Some(cells[col])
}

/// The seeds of one method on one task.
#[derive(Debug, Clone)]
pub struct MethodRuns {
    /// Method name as it should appear in the table ("META", "DR", "RANDOM").
    pub method: String,
    /// One fine-tuning curve per seed (`eval-task<T>.csv` of each run).
    pub seeds: Vec<Curve>,
}

/// Everything one table is made from.
#[derive(Debug, Clone)]
pub struct TaskRuns {
    /// Test task number (4 or 5 in the paper's protocol).
    pub task: usize,
    /// Methods in row order.
    pub methods: Vec<MethodRuns>,
    /// Reference policies evaluated on the same episodes, rendered under the table (may be empty).
    pub references: Vec<ReferenceRow>,
}

/// What to tabulate and how.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSpec {
    /// Columns, in env steps; the last one is where the IQM and Welch's test are taken.
    /// Default [`PAPER_STEPS`]. Every step must be on every run's evaluation grid.
    pub steps: Vec<u64>,
    /// Bootstrap resamples for the IQM interval. Default [`RLIABLE_REPS`].
    pub bootstrap_reps: usize,
    /// Seed of the bootstrap. Each (task, method) gets its own ChaCha8 stream derived from its
    /// names, so a cell does not change when other methods or tasks are added. Default 0.
    pub bootstrap_seed: u64,
    /// The pair for Welch's t-test (first minus second). Default ("META", "DR").
    pub compare: (String, String),
    /// Put the paper's numbers beside ours where the paper has them. Default true.
    pub with_paper: bool,
}

impl Default for TableSpec {
    fn default() -> Self {
        TableSpec {
            steps: PAPER_STEPS.to_vec(),
            bootstrap_reps: RLIABLE_REPS,
            bootstrap_seed: 0,
            compare: ("META".into(), "DR".into()),
            with_paper: true,
        }
    }
}

/// One cell: our summary over seeds at one step, and the paper's number there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Env steps of fine-tuning.
    pub step: u64,
    /// Mean and Student-t 95% CI over seeds.
    pub summary: Summary,
    /// The paper's (mean, ±), if reported.
    pub paper: Option<(f64, f64)>,
    /// The mean as a normalized score ([`normalized_score`]), when the references have a
    /// random and a planner row.
    pub normalized: Option<f64>,
}

/// The (random, planner) returns of a table's references, when both are there and the planner is
/// above random: the two ends of the normalized score.
pub fn score_ends(references: &[ReferenceRow]) -> Option<(f64, f64)> {
    let find = |p: &str| references.iter().find(|r| r.policy == p).map(|r| r.mean);
    match (find("random"), find("planner")) {
        (Some(lo), Some(hi)) if hi > lo => Some((lo, hi)),
        _ => None,
    }
}

/// `(r - random) / (planner - random)`: 0 is uniform random actions, 1 the order-aware planner
/// (the ceiling) on the same evaluation episodes.
pub fn normalized_score(r: f64, (random, planner): (f64, f64)) -> f64 {
    (r - random) / (planner - random)
}

/// One row of a table.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodRow {
    /// Method name.
    pub method: String,
    /// Number of seeds.
    pub n_seeds: usize,
    /// One cell per [`TableSpec::steps`].
    pub cells: Vec<Cell>,
    /// IQM over seeds at the last step, with the bootstrap interval.
    pub iqm: BootstrapCi,
}

/// Welch's test between two rows, or why it could not be computed.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// First method (t > 0 when it is better).
    pub a: String,
    /// Second method.
    pub b: String,
    /// Env steps where the test was taken.
    pub step: u64,
    /// The test, or the reason it is undefined (e.g. fewer than 2 seeds).
    pub result: std::result::Result<Welch, String>,
}

/// The numbers of one table.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTable {
    /// Test task.
    pub task: usize,
    /// Rows in input order.
    pub rows: Vec<MethodRow>,
    /// Welch's test of [`TableSpec::compare`], if both methods are present.
    pub comparison: Option<Comparison>,
    /// Reference policies, copied from the input.
    pub references: Vec<ReferenceRow>,
    /// Each method's adaptation from its own start.
    pub adaptation: Vec<Adaptation>,
}

/// Per-seed returns of a method at exactly `step` env steps.
pub fn values_at(runs: &MethodRuns, step: u64) -> Result<Vec<f64>> {
    if runs.seeds.is_empty() {
        return Err(Error::NoRuns(runs.method.clone()));
    }
    check_same_grid(&runs.seeds)?;
    runs.seeds
        .iter()
        .map(|c| {
            c.at_env_steps(step).map(|r| r.mean_return).ok_or_else(|| Error::MissingStep {
                method: runs.method.clone(),
                step,
                grid: c.grid_summary(),
            })
        })
        .collect()
}

/// A ChaCha8 stream for one bootstrap, named so that it is independent of what else is in the
/// report (FNV-1a of the name as the stream id).
fn bootstrap_rng(seed: u64, name: &str) -> ChaCha8Rng {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(h);
    rng
}

fn last_step(spec: &TableSpec) -> Result<u64> {
    spec.steps.last().copied().ok_or_else(|| crate::error::domain("table steps", "[]", "at least one step"))
}

/// Compute one table's numbers.
pub fn compute_table(runs: &TaskRuns, spec: &TableSpec) -> Result<TaskTable> {
    let last = last_step(spec)?;
    let ends = score_ends(&runs.references);
    let mut rows = Vec::with_capacity(runs.methods.len());
    for m in &runs.methods {
        let mut cells = Vec::with_capacity(spec.steps.len());
        for &step in &spec.steps {
            let summary = stats::summarize(&values_at(m, step)?)?;
            let paper = if spec.with_paper { paper_cell(runs.task, &m.method, step) } else { None };
            let normalized = ends.map(|e| normalized_score(summary.mean, e));
            cells.push(Cell { step, summary, paper, normalized });
        }
        let mut rng = bootstrap_rng(spec.bootstrap_seed, &format!("task{}/{}", runs.task, m.method));
        let iqm = stats::stratified_bootstrap_iqm(&[values_at(m, last)?], spec.bootstrap_reps, &mut rng)?;
        rows.push(MethodRow { method: m.method.clone(), n_seeds: m.seeds.len(), cells, iqm });
    }
    let find = |name: &str| runs.methods.iter().find(|m| m.method == name);
    let comparison = match (find(&spec.compare.0), find(&spec.compare.1)) {
        (Some(a), Some(b)) => Some(Comparison {
            a: a.method.clone(),
            b: b.method.clone(),
            step: last,
            result: stats::welch_t_test(&values_at(a, last)?, &values_at(b, last)?).map_err(|e| e.to_string()),
        }),
        _ => None,
    };
    let adaptation = runs.methods.iter().map(adaptation).collect::<Result<Vec<_>>>()?;
    Ok(TaskTable { task: runs.task, rows, comparison, references: runs.references.clone(), adaptation })
}

/// `-44.21 ± 2.86`, or `-44.21 (1 seed)` when the interval is undefined.
fn fmt_summary(s: &Summary) -> String {
    match s.ci95 {
        Some(h) => format!("{:.2} ± {:.2}", s.mean, h),
        None => format!("{:.2} (1 seed)", s.mean),
    }
}

/// `10,000`.
pub(crate) fn thousands(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn seeds_phrase(rows: &[MethodRow]) -> String {
    match rows.first() {
        Some(r) if rows.iter().all(|x| x.n_seeds == r.n_seeds) => {
            format!("n = {} seed{} per method", r.n_seeds, if r.n_seeds == 1 { "" } else { "s" })
        }
        _ => format!(
            "seeds per method: {}",
            rows.iter().map(|r| format!("{} {}", r.method, r.n_seeds)).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Render one table (heading, caption, table, IQM, Welch, references) as Markdown.
pub fn render_table(t: &TaskTable, spec: &TableSpec) -> Result<String> {
    let last = last_step(spec)?;
    let paper = if spec.with_paper { paper_table(t.task) } else { None };
    let mut s = String::new();
    match paper {
        Some(p) => writeln!(s, "## {}: fine-tuning on task {} (the paper's {})\n", p.label, t.task, p.paper_task),
        None => writeln!(s, "## Fine-tuning on task {}\n", t.task),
    }
    .ok();
    writeln!(
        s,
        "Team return after the given number of fine-tuning env steps: mean ± 95% confidence interval over \
         seeds (Student t, df = seeds - 1; {}), each seed's value being its mean over the evaluation episodes.",
        seeds_phrase(&t.rows)
    )
    .ok();
    if let Some((lo, hi)) = score_ends(&t.references) {
        writeln!(
            s,
            "In brackets, the normalized score (R - random) / (planner - random) of the mean: 0 is uniform random \
             actions ({lo:.2}), 1 the order-aware planner ({hi:.2}), both on the same evaluation episodes."
        )
        .ok();
    }
    if let Some(p) = paper {
        writeln!(
            s,
            "\"paper\" columns: Hu et al. 2023 {} (5 seeds; the paper calls its ± a 95% CI in the figures and a \
             standard deviation in Section 5.2).",
            p.label
        )
        .ok();
    }
    s.push('\n');
    // Header.
    let mut head = String::from("| Policy |");
    let mut rule = String::from("|---|");
    for &step in &spec.steps {
        write!(head, " {} steps |", thousands(step)).ok();
        rule.push_str("---:|");
        if paper.is_some() {
            head.push_str(" paper |");
            rule.push_str("---:|");
        }
    }
    writeln!(s, "{head}\n{rule}").ok();
    for r in &t.rows {
        write!(s, "| {} |", r.method).ok();
        for c in &r.cells {
            match c.normalized {
                Some(v) => write!(s, " {} ({v:.2}) |", fmt_summary(&c.summary)).ok(),
                None => write!(s, " {} |", fmt_summary(&c.summary)).ok(),
            };
            if paper.is_some() {
                match c.paper {
                    Some((m, h)) => write!(s, " {m:.2} ± {h:.2} |").ok(),
                    None => write!(s, " — |").ok(),
                };
            }
        }
        s.push('\n');
    }
    // IQM.
    let reps = t.rows.first().map_or(spec.bootstrap_reps, |r| r.iqm.reps);
    writeln!(
        s,
        "\nInterquartile mean at {} steps with a 95% stratified bootstrap interval (rliable's method: \
         scipy `trim_mean(x, 0.25)`; percentile interval of {} resamples of the seeds, bootstrap seed {}):\n",
        thousands(last),
        thousands(reps as u64),
        spec.bootstrap_seed
    )
    .ok();
    writeln!(s, "| Policy | IQM | 95% CI | seeds |\n|---|---:|---:|---:|").ok();
    for r in &t.rows {
        writeln!(s, "| {} | {:.2} | [{:.2}, {:.2}] | {} |", r.method, r.iqm.point, r.iqm.lo, r.iqm.hi, r.n_seeds).ok();
    }
    // Welch.
    match &t.comparison {
        Some(c) => match &c.result {
            Ok(w) => writeln!(
                s,
                "\nWelch's t-test, {} vs {} at {} steps (two-sided): t = {:.3}, df = {:.2}, p = {}.",
                c.a,
                c.b,
                thousands(c.step),
                w.t,
                w.df,
                fmt_p(w.p)
            ),
            Err(why) => writeln!(
                s,
                "\nWelch's t-test, {} vs {} at {} steps: not computed ({why}).",
                c.a,
                c.b,
                thousands(c.step)
            ),
        },
        None => writeln!(
            s,
            "\nWelch's t-test, {} vs {}: not computed (a method is missing from this table).",
            spec.compare.0, spec.compare.1
        ),
    }
    .ok();
    s.push('\n');
    s.push_str(&render_adaptation(&t.adaptation));
    if !t.references.is_empty() {
        s.push('\n');
        s.push_str(&render_reference_rows(&t.references));
    }
    Ok(s)
}

/// How fine-tuning moved a method away from its own starting point: its gain, its dip and how
/// many seeds went up (docs/experiments/which-finetuning-settings-adapt.md defines them).
#[derive(Debug, Clone, PartialEq)]
pub struct Adaptation {
    /// Method name.
    pub method: String,
    /// Mean over seeds at the first evaluation point (zero-shot).
    pub start: f64,
    /// The lowest point of the mean-over-seeds curve, and its env steps.
    pub worst: (f64, u64),
    /// Mean over seeds at the last evaluation point.
    pub end: f64,
    /// Per-seed gain (last - first point), summarized over seeds.
    pub gain: Summary,
    /// Seeds whose gain is > 0.
    pub seeds_up: usize,
    /// Mean wall time of one run (its last row's `wall_s`), s.
    pub wall_s: f64,
}

/// [`Adaptation`] of one method's runs.
pub fn adaptation(runs: &MethodRuns) -> Result<Adaptation> {
    let band = crate::curves::aggregate(&runs.seeds)?;
    let (Some(&start), Some(&end)) = (band.mean.first(), band.mean.last()) else {
        return Err(Error::NoRuns(runs.method.clone()));
    };
    let (k, worst) =
        band.mean.iter().copied().enumerate().fold((0, f64::INFINITY), |b, (i, v)| if v < b.1 { (i, v) } else { b });
    let gains: Vec<f64> = runs
        .seeds
        .iter()
        .map(|c| c.rows.last().map_or(0.0, |r| r.mean_return) - c.rows.first().map_or(0.0, |r| r.mean_return))
        .collect();
    let walls: Vec<f64> = runs.seeds.iter().map(|c| c.rows.last().map_or(0.0, |r| r.wall_s)).collect();
    Ok(Adaptation {
        method: runs.method.clone(),
        start,
        worst: (worst, band.env_steps[k]),
        end,
        gain: stats::summarize(&gains)?,
        seeds_up: gains.iter().filter(|&&g| g > 0.0).count(),
        wall_s: stats::mean(&walls)?,
    })
}

/// The adaptation table of one task.
pub fn render_adaptation(rows: &[Adaptation]) -> String {
    let mut s = String::from(
        "Adaptation: the mean curve's start, its lowest point (dip = lowest - start) and end; the gain \
         (end - start) per seed, mean ± 95% CI over seeds; seeds that gained; wall time per run.\n\n\
         | Policy | start | lowest (at step) | dip | end | gain | seeds up | wall s |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for a in rows {
        writeln!(
            s,
            "| {} | {:.2} | {:.2} ({}) | {:.2} | {:.2} | {} | {}/{} | {:.1} |",
            a.method,
            a.start,
            a.worst.0,
            thousands(a.worst.1),
            a.worst.0 - a.start,
            a.end,
            fmt_summary(&a.gain),
            a.seeds_up,
            a.gain.n,
            a.wall_s
        )
        .ok();
    }
    s
}

/// p-values: 4 significant digits, scientific below 1e-4.
fn fmt_p(p: f64) -> String {
    if p < 1e-4 {
        format!("{p:.3e}")
    } else {
        format!("{p:.4}")
    }
}

/// The whole `tables.md`: one table per task in input order, then (with more than one task) the
/// IQM of each method over all tasks, stratified by task.
pub fn render_tables(tasks: &[TaskRuns], spec: &TableSpec) -> Result<String> {
    let last = last_step(spec)?;
    let mut s = String::from("# Fine-tuning on the test tasks (Tables 1-2)\n\n");
    for t in tasks {
        s.push_str(&render_table(&compute_table(t, spec)?, spec)?);
        s.push('\n');
    }
    if tasks.len() > 1 {
        let mut names: Vec<&str> = Vec::new();
        for m in tasks.iter().flat_map(|t| &t.methods) {
            if !names.contains(&m.method.as_str()) {
                names.push(&m.method);
            }
        }
        let task_list = tasks.iter().map(|t| t.task.to_string()).collect::<Vec<_>>().join(", ");
        writeln!(
            s,
            "## All test tasks\n\nInterquartile mean at {} steps over all runs of tasks {task_list}, with a 95% \
             stratified bootstrap interval (seeds resampled within each task, {} resamples, bootstrap seed {}):\n",
            thousands(last),
            thousands(spec.bootstrap_reps as u64),
            spec.bootstrap_seed
        )
        .ok();
        writeln!(s, "| Policy | IQM | 95% CI | runs |\n|---|---:|---:|---:|").ok();
        for name in names {
            let strata = tasks
                .iter()
                .filter_map(|t| t.methods.iter().find(|m| m.method == name))
                .map(|m| values_at(m, last))
                .collect::<Result<Vec<_>>>()?;
            let runs: usize = strata.iter().map(Vec::len).sum();
            let mut rng = bootstrap_rng(spec.bootstrap_seed, &format!("all/{name}"));
            let ci = stats::stratified_bootstrap_iqm(&strata, spec.bootstrap_reps, &mut rng)?;
            writeln!(s, "| {name} | {:.2} | [{:.2}, {:.2}] | {runs} |", ci.point, ci.lo, ci.hi).ok();
        }
    }
    Ok(s)
}

/// A reference policy's score on the evaluation episodes (a row of a run's `references.csv`:
/// `policy,mean_return,ci95,std,n`).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// Policy id as the run writes it (`zero`, `random`, `scripted`) or any display name.
    pub policy: String,
    /// Mean team return.
    pub mean: f64,
    /// Student-t 95% half-width over the evaluation episodes.
    pub ci95: f64,
    /// Standard deviation over the evaluation episodes.
    pub std: f64,
    /// Number of evaluation episodes.
    pub n: u64,
}

impl ReferenceRow {
    /// A reader's name for the policy ids the CLI writes; other names pass through.
    pub fn display_name(&self) -> &str {
        match self.policy.as_str() {
            "zero" => "stand still (zero action)",
            "random" => "uniform random actions",
            "scripted" => "scripted controller (knows the order)",
            "scripted-inferred" => "scripted controller (order inferred from rewards)",
            "planner" => "planner (knows the order and the dynamics)",
            other => other,
        }
    }
}

/// Header of `references.csv`.
pub const REFERENCES_HEADER: &str = "policy,mean_return,ci95,std,n";

/// Read a run's `references.csv`.
pub fn read_references(path: impl AsRef<Path>) -> Result<Vec<ReferenceRow>> {
    let path = path.as_ref();
    let io = |cause| Error::Io { path: path.to_path_buf(), cause };
    let text = std::fs::read_to_string(path).map_err(io)?;
    parse_references(&text, path)
}

/// Parse `references.csv` text; `source` names it in errors.
pub fn parse_references(text: &str, source: impl AsRef<Path>) -> Result<Vec<ReferenceRow>> {
    let path = source.as_ref().to_path_buf();
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
    let csv_err = |e: csv::Error| Error::Csv {
        path: path.clone(),
        line: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    };
    let header = rdr.headers().map_err(csv_err)?.clone();
    if header.iter().collect::<Vec<_>>().join(",") != REFERENCES_HEADER {
        return Err(Error::BadHeader {
            path,
            found: header.iter().collect::<Vec<_>>().join(","),
            expected: REFERENCES_HEADER.into(),
        });
    }
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(csv_err)?;
        let line = rec.position().map_or(0, |p| p.line());
        let bad = |i: usize| Error::NotANumber {
            path: path.clone(),
            line,
            column: header.get(i).unwrap_or("?").to_string(),
            value: rec.get(i).unwrap_or("").to_string(),
        };
        let float = |i: usize| match rec.get(i).unwrap_or("").parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(i)),
        };
        rows.push(ReferenceRow {
            policy: rec.get(0).unwrap_or("").to_string(),
            mean: float(1)?,
            ci95: float(2)?,
            std: float(3)?,
            n: rec.get(4).unwrap_or("").parse::<u64>().map_err(|_| bad(4))?,
        });
    }
    Ok(rows)
}

/// The reference policies as a small Markdown table to put under a results table, e.g.
/// `| scripted controller (knows the order) | -22.60 ± 2.20 | 100 |`. Their ± is over evaluation
/// episodes (they have no seeds to vary: fixed policies on the same fixed episodes).
pub fn render_reference_rows(rows: &[ReferenceRow]) -> String {
    let mut s = String::from(
        "Reference policies on the same evaluation episodes (mean ± 95% CI over episodes, not seeds):\n\n\
         | Reference policy | team return | episodes |\n|---|---:|---:|\n",
    );
    for r in rows {
        writeln!(s, "| {} | {:.2} ± {:.2} | {} |", r.display_name(), r.mean, r.ci95, r.n).ok();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_separators() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(2000), "2,000");
        assert_eq!(thousands(10000), "10,000");
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn paper_cells() {
        assert_eq!(paper_cell(4, "META", 0), Some((-44.21, 2.86)));
        assert_eq!(paper_cell(4, "META", 10_000), Some((-37.32, 1.85)));
        assert_eq!(paper_cell(4, "DR", 10_000), Some((-52.22, 4.12)));
        assert_eq!(paper_cell(4, "RANDOM", 0), Some((-121.32, 3.54)));
        assert_eq!(paper_cell(5, "META", 0), Some((-43.78, 2.81)));
        assert_eq!(paper_cell(5, "RANDOM", 10_000), Some((-44.38, 3.48)));
        assert_eq!(paper_cell(5, "DR", 10_000), Some((-50.28, 2.88)));
        assert_eq!(paper_cell(5, "META", 125), None);
        assert_eq!(paper_cell(1, "META", 0), None);
    }

    fn curve(returns: &[f64], wall: f64) -> Curve {
        let mut text = String::from(crate::curves::HEADER);
        for (i, r) in returns.iter().enumerate() {
            text.push_str(&format!("\n{},{},0,{},{r},0,0,100", 5 * i, 125 * i, wall * i as f64));
        }
        Curve::parse(text.as_bytes(), "test.csv").unwrap()
    }

    #[test]
    fn adaptation_measures_on_hand_made_curves() {
        // Seed gains +1 and +3 (mean 2, CI 12.706 * sqrt(2) / sqrt(2) = 12.706); the mean curve
        // is -10, -12, -8: lowest -12 at 125 steps, dip -2.
        let runs = MethodRuns {
            method: "META".into(),
            seeds: vec![curve(&[-10.0, -11.0, -9.0], 1.0), curve(&[-10.0, -13.0, -7.0], 3.0)],
        };
        let a = adaptation(&runs).unwrap();
        assert_eq!((a.start, a.worst, a.end), (-10.0, (-12.0, 125), -8.0));
        assert_eq!((a.gain.mean, a.seeds_up, a.wall_s), (2.0, 2, 4.0));
        assert!((a.gain.ci95.unwrap() - 12.706_204_736).abs() < 1e-6, "{:?}", a.gain);
        let md = render_adaptation(&[a]);
        assert!(md.contains("| META | -10.00 | -12.00 (125) | -2.00 | -8.00 | 2.00 ± 12.71 | 2/2 | 4.0 |"), "{md}");
    }
}
