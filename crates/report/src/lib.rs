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
//! - [`stats`]: mean, std, t interval, IQM, stratified bootstrap, Welch's t-test, Student t.
//! - [`curves`]: read and validate run CSVs, average seeds into a [`Band`].
//! - [`tables`]: `tables.md` (Tables 1-2) and the reference policies' rows.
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

pub mod curves;
pub mod error;
pub mod plot;
pub mod stats;
pub mod tables;

pub use curves::{aggregate, read_curves, Band, Curve, Row, XAxis};
pub use error::{Error, Result};
pub use plot::{plot_curves, plot_panels, LegendPosition, Panel, PlotSpec, Series};
pub use stats::{BootstrapCi, Summary, Welch};
pub use tables::{
    compute_table, normalized_score, paper_cell, read_references, render_reference_rows, render_table, render_tables,
    score_ends, values_at, MethodRuns, ReferenceRow, TableSpec, TaskRuns, TaskTable, PAPER_STEPS,
};
