//! Learning curves: read the run CSVs, align seeds, average them into a band.
//!
//! A run writes one row per evaluation point with the header
//! `episode,env_steps,updates,wall_s,mean_return,ci95,std,n` (`epoch` instead of `episode` for
//! pre-training, `iteration` for MAPPO runs, which count PPO iterations). Each CSV is one seed of one method; [`aggregate`] turns the seeds of a method into
//! a per-step mean with a Student-t 95% band *over seeds* (the CSV's own `ci95` column is the
//! interval over evaluation episodes within one run, which is a different and much narrower
//! question, so it is kept in [`Row`] but not used for the band).
//!
//! Seeds are averaged only if they were evaluated at exactly the same points (same first column
//! and same env steps, row by row): silently interpolating or truncating would hide an
//! interrupted run, so a mismatch is an [`Error::GridMismatch`] naming both files.

use crate::error::{Error, Result};
use crate::stats;
use std::path::{Path, PathBuf};

/// The columns after the first one, in the order runs write them.
pub const COLUMNS: [&str; 7] = ["env_steps", "updates", "wall_s", "mean_return", "ci95", "std", "n"];

/// Allowed names of the first column: fine-tuning / training curves count episodes, pre-training
/// curves count epochs, MAPPO's curves PPO iterations.
pub const FIRST_COLUMNS: [&str; 3] = ["episode", "epoch", "iteration"];

/// The header of a fine-tuning curve, as a string (for messages and writers).
pub const HEADER: &str = "episode,env_steps,updates,wall_s,mean_return,ci95,std,n";

/// The header a run writes when its first column is `first` (one of [`FIRST_COLUMNS`]).
pub fn header(first: &str) -> String {
    format!("{first},{}", COLUMNS.join(","))
}

/// What to put on the x axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XAxis {
    /// The first column (episode or epoch): Figure 5's "epochs".
    First,
    /// Environment steps: Figure 6's "fine-tuning env steps" and the tables' columns.
    EnvSteps,
    /// Wall-clock seconds since the run started (the mean over seeds at each row): what a
    /// learner costs, for learners whose env steps cost different amounts of time.
    WallSeconds,
}

/// One evaluation point of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Episode (fine-tuning) or epoch (pre-training) at which the evaluation ran.
    pub x: u64,
    /// Environment steps taken so far by the learner (fine-tuning: 25 per episode).
    pub env_steps: u64,
    /// Gradient updates so far.
    pub updates: u64,
    /// Wall-clock seconds since the run started.
    pub wall_s: f64,
    /// Mean team return over the `n` evaluation episodes.
    pub mean_return: f64,
    /// Student-t 95% half-width over the evaluation episodes (within this run).
    pub ci95: f64,
    /// Standard deviation over the evaluation episodes.
    pub std: f64,
    /// Number of evaluation episodes.
    pub n: u64,
}

impl Row {
    /// The CSV fields of this row as a run writes them: counts as integers, wall seconds to the
    /// millisecond, the returns in their shortest exact form (so [`Curve::parse`] reads back the
    /// same bits).
    pub fn fields(&self) -> Vec<String> {
        vec![
            self.x.to_string(),
            self.env_steps.to_string(),
            self.updates.to_string(),
            format!("{:.3}", self.wall_s),
            format!("{:?}", self.mean_return),
            format!("{:?}", self.ci95),
            format!("{:?}", self.std),
            self.n.to_string(),
        ]
    }
}

/// One run's learning curve (one seed of one method).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Where it was read from (used in error messages; `<memory>` for parsed text).
    pub source: PathBuf,
    /// Name of the first column: `episode` or `epoch`.
    pub first_column: String,
    /// Rows in file order.
    pub rows: Vec<Row>,
}

impl Curve {
    /// Read a run CSV from disk.
    pub fn read(path: impl AsRef<Path>) -> Result<Curve> {
        let path = path.as_ref();
        let file = std::fs::File::open(path).map_err(|cause| Error::Io { path: path.to_path_buf(), cause })?;
        Curve::parse(std::io::BufReader::new(file), path)
    }

    /// Parse a run CSV from any reader; `source` names it in errors.
    pub fn parse(reader: impl std::io::Read, source: impl AsRef<Path>) -> Result<Curve> {
        let path = source.as_ref().to_path_buf();
        let csv_err = |e: csv::Error, path: &Path| Error::Csv {
            path: path.to_path_buf(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        };
        let mut rdr = csv::ReaderBuilder::new().has_headers(true).trim(csv::Trim::All).from_reader(reader);
        let header = rdr.headers().map_err(|e| csv_err(e, &path))?.clone();
        let names: Vec<&str> = header.iter().collect();
        let ok = names.len() == 1 + COLUMNS.len()
            && FIRST_COLUMNS.contains(&names[0])
            && names[1..].iter().zip(COLUMNS).all(|(a, b)| *a == b);
        if !ok {
            return Err(Error::BadHeader {
                path,
                found: names.join(","),
                expected: format!("{{{}}},{}", FIRST_COLUMNS.join("|"), COLUMNS.join(",")),
            });
        }
        let first_column = names[0].to_string();
        let mut rows = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| csv_err(e, &path))?;
            let line = rec.position().map_or(0, |p| p.line());
            let field = |i: usize| rec.get(i).unwrap_or("");
            let bad = |i: usize| Error::NotANumber {
                path: path.clone(),
                line,
                column: header.get(i).unwrap_or("?").to_string(),
                value: field(i).to_string(),
            };
            let int = |i: usize| field(i).parse::<u64>().map_err(|_| bad(i));
            let float = |i: usize| match field(i).parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(bad(i)),
            };
            rows.push(Row {
                x: int(0)?,
                env_steps: int(1)?,
                updates: int(2)?,
                wall_s: float(3)?,
                mean_return: float(4)?,
                ci95: float(5)?,
                std: float(6)?,
                n: int(7)?,
            });
        }
        if rows.is_empty() {
            return Err(Error::EmptyCurve { path });
        }
        Ok(Curve { source: path, first_column, rows })
    }

    /// The x values on the chosen axis.
    pub fn xs(&self, axis: XAxis) -> Vec<f64> {
        self.rows.iter().map(|r| if axis == XAxis::First { r.x } else { r.env_steps } as f64).collect()
    }

    /// The `mean_return` column.
    pub fn returns(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r.mean_return).collect()
    }

    /// The evaluation at exactly `env_steps`, if the run has one.
    pub fn at_env_steps(&self, env_steps: u64) -> Option<&Row> {
        self.rows.iter().find(|r| r.env_steps == env_steps)
    }

    /// A short description of the grid for messages: `episode 0..400 (81 rows), env_steps 0..10000`.
    pub fn grid_summary(&self) -> String {
        let (a, b) = (self.rows[0], self.rows[self.rows.len() - 1]);
        format!(
            "{} {}..{} ({} rows), env_steps {}..{}",
            self.first_column,
            a.x,
            b.x,
            self.rows.len(),
            a.env_steps,
            b.env_steps
        )
    }
}

/// Read several run CSVs (the seeds of one method), failing on the first bad file.
pub fn read_curves<P: AsRef<Path>>(paths: &[P]) -> Result<Vec<Curve>> {
    paths.iter().map(Curve::read).collect()
}

/// The seeds of one method averaged step by step.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Name of the first column of the runs (`episode` or `epoch`).
    pub first_column: String,
    /// First-column values (episode or epoch), shared by all seeds.
    pub x: Vec<u64>,
    /// Env steps, shared by all seeds.
    pub env_steps: Vec<u64>,
    /// Mean over seeds of `wall_s` (seeds share the grid, not the clock).
    pub wall_s: Vec<f64>,
    /// Mean over seeds of `mean_return`.
    pub mean: Vec<f64>,
    /// Sample std over seeds (0 for one seed).
    pub std: Vec<f64>,
    /// Student-t 95% half-width over seeds (df = seeds - 1); `None` for a single seed, where it is
    /// undefined (plots then draw the line without a band).
    pub ci95: Option<Vec<f64>>,
    /// Number of seeds averaged.
    pub n_seeds: usize,
}

impl Band {
    /// x values on the chosen axis, as f64 for plotting.
    pub fn xs(&self, axis: XAxis) -> Vec<f64> {
        match axis {
            XAxis::First => self.x.iter().map(|&v| v as f64).collect(),
            XAxis::EnvSteps => self.env_steps.iter().map(|&v| v as f64).collect(),
            XAxis::WallSeconds => self.wall_s.clone(),
        }
    }
}

/// Check that every curve has the first curve's grid (first column name, x and env steps, row by
/// row).
pub fn check_same_grid(curves: &[Curve]) -> Result<()> {
    let Some(first) = curves.first() else { return Ok(()) };
    for c in &curves[1..] {
        let mismatch =
            |detail: String| Error::GridMismatch { first: first.source.clone(), other: c.source.clone(), detail };
        if c.first_column != first.first_column {
            return Err(mismatch(format!("first column `{}` vs `{}`", first.first_column, c.first_column)));
        }
        if let Some(i) = first.rows.iter().zip(&c.rows).position(|(a, b)| a.x != b.x || a.env_steps != b.env_steps) {
            let (a, b) = (first.rows[i], c.rows[i]);
            return Err(mismatch(format!(
                "row {}: {} {} / env_steps {} vs {} {} / env_steps {}",
                i + 1,
                first.first_column,
                a.x,
                a.env_steps,
                c.first_column,
                b.x,
                b.env_steps
            )));
        }
        if c.rows.len() != first.rows.len() {
            return Err(mismatch(format!(
                "{} rows vs {} rows ({} vs {})",
                first.rows.len(),
                c.rows.len(),
                first.grid_summary(),
                c.grid_summary()
            )));
        }
    }
    Ok(())
}

/// Average the seeds of one method: per evaluation point, the mean over seeds and the Student-t
/// 95% half-width over seeds.
pub fn aggregate(curves: &[Curve]) -> Result<Band> {
    let Some(first) = curves.first() else {
        return Err(Error::NoCurves);
    };
    check_same_grid(curves)?;
    let k = first.rows.len();
    let mut band = Band {
        first_column: first.first_column.clone(),
        x: first.rows.iter().map(|r| r.x).collect(),
        env_steps: first.rows.iter().map(|r| r.env_steps).collect(),
        wall_s: (0..k).map(|i| curves.iter().map(|c| c.rows[i].wall_s).sum::<f64>() / curves.len() as f64).collect(),
        mean: Vec::with_capacity(k),
        std: Vec::with_capacity(k),
        ci95: if curves.len() > 1 { Some(Vec::with_capacity(k)) } else { None },
        n_seeds: curves.len(),
    };
    let mut at = Vec::with_capacity(curves.len());
    for i in 0..k {
        at.clear();
        at.extend(curves.iter().map(|c| c.rows[i].mean_return));
        let s = stats::summarize(&at, stats::Quantile::Exact)?;
        band.mean.push(s.mean);
        band.std.push(s.std);
        if let (Some(v), Some(h)) = (band.ci95.as_mut(), s.interval()) {
            v.push(h);
        }
    }
    Ok(band)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(text: &str, name: &str) -> Result<Curve> {
        Curve::parse(text.as_bytes(), name)
    }

    const A: &str = "episode,env_steps,updates,wall_s,mean_return,ci95,std,n\n\
                     0,0,0,0.1,-100.0,3.0,5.0,10\n5,125,10,0.2,-90.0,3.0,5.0,10\n";

    #[test]
    fn parses_rows() {
        let c = curve(A, "a.csv").unwrap();
        assert_eq!(c.first_column, "episode");
        assert_eq!(c.rows.len(), 2);
        assert_eq!(c.rows[1].env_steps, 125);
        assert_eq!(c.returns(), vec![-100.0, -90.0]);
    }

    #[test]
    fn no_seeds_is_an_error_not_an_empty_band() {
        assert!(matches!(aggregate(&[]), Err(Error::NoCurves)));
    }

    #[test]
    fn the_wall_axis_is_the_mean_over_seeds() {
        let b: &str = "episode,env_steps,updates,wall_s,mean_return,ci95,std,n\n\
                       0,0,0,0.3,-100.0,3.0,5.0,10\n5,125,10,0.6,-80.0,3.0,5.0,10\n";
        let band = aggregate(&[curve(A, "a.csv").unwrap(), curve(b, "b.csv").unwrap()]).unwrap();
        let wall = band.xs(XAxis::WallSeconds);
        assert!((wall[0] - 0.2).abs() < 1e-12 && (wall[1] - 0.4).abs() < 1e-12, "{wall:?}");
        assert_eq!(band.xs(XAxis::EnvSteps), vec![0.0, 125.0]);
    }

    #[test]
    fn single_seed_has_no_band() {
        let b = aggregate(&[curve(A, "a.csv").unwrap()]).unwrap();
        assert_eq!(b.mean, vec![-100.0, -90.0]);
        assert!(b.ci95.is_none());
    }
}
