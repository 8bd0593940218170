//! chrono-report: turns run CSVs into the paper's tables and figures.
//!
//! The experiment writes one CSV per run (a seed of a method on a task); this crate reads them,
//! aligns the seeds, and produces what Hu et al. 2023 report: learning curves with a shaded 95%
//! band (Figures 5-9), and Tables 1-2 (mean ± 95% CI at fixed fine-tuning steps) with our numbers
//! next to the paper's. Two additions the paper lacks, because 5 seeds are few: the interquartile
//! mean with rliable's stratified bootstrap interval, and Welch's t-test of META vs DR.
//!
//! The library takes data in memory (method -> seeds -> curve) and leaves the run-directory layout
//! to the CLI; randomness (the bootstrap) comes from a seed the caller passes, so a report is
//! reproducible bit for bit.
//!
//! - [`stats`]: chrono-stats, re-exported: mean, std, t interval, IQM, stratified bootstrap,
//!   Welch's t-test, Student t. The report's intervals are over seeds with the exact t quantile.
//! - [`curves`]: read and validate run CSVs, average seeds into a [`Band`].
//! - [`runs`]: a table's input: each method's seeds on a task, and the task's references.
//! - [`tables`]: the numbers of one table (cells over seeds, IQM, Welch's test) per task.
//! - [`document`]: `tables.md`, the Markdown document of those tables.
//! - [`paper`]: the paper's Tables 1-2 as published.
//! - [`adaptation`]: each method's start, dip, end and gain under fine-tuning.
//! - [`normalized`]: the normalized score between random actions and the planner.
//! - [`references`]: a run's `references.csv` and its small table.
//! - [`markdown`]: how numbers are written in the tables.
//! - [`plot`]: SVG / PNG figures with an embedded font (no system fontconfig needed).
//!
//! ```no_run
//! use chrono_report::*;
//! # fn main() -> chrono_report::Result<()> {
//! // The CLI decides where runs live; here, seeds 0..5 of each method on task 4.
//! let runs = |m: &str| -> Result<Vec<Curve>> {
//!     read_curves(&(0..5).map(|s| format!("runs/{m}-s{s}/eval-task4.csv")).collect::<Vec<_>>())
//! };
//! let task4 = TaskRuns {
//!     task: 4,
//!     methods: vec![
//!         MethodRuns { method: "META".into(), seeds: runs("meta")? },
//!         MethodRuns { method: "DR".into(), seeds: runs("dr")? },
//!         MethodRuns { method: "RANDOM".into(), seeds: runs("random")? },
//!     ],
//!     references: read_references("runs/meta-s0/references.csv")?,
//! };
//! std::fs::write("tables.md", render_tables(&[task4.clone()], &TableSpec::default())?).ok();
//! let series = task4
//!     .methods
//!     .iter()
//!     .map(|m| Ok(Series::from_band(m.method.clone(), &aggregate(&m.seeds)?, XAxis::EnvSteps)))
//!     .collect::<Result<Vec<_>>>()?;
//! plot_curves(&series, &PlotSpec::fine_tuning("Figure 6: task 4"), "fig6-task4.svg")?;
//! plot_curves(&series, &PlotSpec::fine_tuning("Figure 6: task 4"), "fig6-task4.png")?;
//! # Ok(())
//! # }
//! ```

pub mod adaptation;
pub mod curves;
pub mod document;
pub mod error;
pub mod markdown;
pub mod normalized;
pub mod paper;
pub mod plot;
pub mod references;
pub mod runs;
pub mod tables;

pub use adaptation::{adaptation, render_adaptation, Adaptation};
pub use chrono_stats as stats;
pub use chrono_stats::{BootstrapCi, Summary, Welch};
pub use curves::{aggregate, read_curves, Band, Curve, Row, XAxis};
pub use document::{render_table, render_tables};
pub use error::{Error, Result};
pub use normalized::{normalized_score, score_ends};
pub use paper::{paper_cell, paper_table, PaperTable, PAPER_STEPS, PAPER_TABLES};
pub use plot::{plot_curves, plot_panels, LegendPosition, Panel, PlotSpec, Series};
pub use references::{parse_references, read_references, render_reference_rows, ReferenceRow, REFERENCES_HEADER};
pub use runs::{values_at, MethodRuns, TaskRuns};
pub use tables::{compute_table, Cell, Comparison, MethodRow, TableSpec, TaskTable, RLIABLE_REPS};
