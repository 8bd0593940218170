//! The numbers of `tables.md`: the paper's Tables 1-2 with our numbers next to theirs.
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
//! The API takes the data in memory ([`TaskRuns`]: method -> seeds -> [`crate::curves::Curve`]),
//! so the CLI decides the run-directory layout. [`compute_table`] returns the numbers
//! ([`TaskTable`]) for anyone who wants them without Markdown;
//! [`crate::document::render_tables`] writes the document.

use crate::adaptation::{adaptation, Adaptation};
use crate::error::{Error, Result};
use crate::normalized::{normalized_score, score_ends};
use crate::paper::{paper_cell, PAPER_STEPS};
use crate::references::ReferenceRow;
use crate::runs::{values_at, TaskRuns};
use crate::stats::{self, BootstrapCi, Quantile, Summary, Welch};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// rliable's default number of bootstrap resamples (`get_interval_estimates(reps=50000)`).
pub const RLIABLE_REPS: usize = 50_000;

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

/// A ChaCha8 stream for one bootstrap, named so that it is independent of what else is in the
/// report (FNV-1a of the name as the stream id).
pub(crate) fn bootstrap_rng(seed: u64, name: &str) -> ChaCha8Rng {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(h);
    rng
}

pub(crate) fn last_step(spec: &TableSpec) -> Result<u64> {
    spec.steps.last().copied().ok_or(Error::NoSteps)
}

/// Compute one table's numbers.
pub fn compute_table(runs: &TaskRuns, spec: &TableSpec) -> Result<TaskTable> {
    let last = last_step(spec)?;
    let ends = score_ends(&runs.references);
    let mut rows = Vec::with_capacity(runs.methods.len());
    for m in &runs.methods {
        let mut cells = Vec::with_capacity(spec.steps.len());
        for &step in &spec.steps {
            let summary = stats::summarize(&values_at(m, step)?, Quantile::Exact)?;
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
