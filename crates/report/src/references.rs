//! A run's reference policies (`references.csv`: standing still, random actions, the scripted
//! controller, the planner on the run's evaluation episodes): reading them and their small
//! Markdown table.

use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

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
