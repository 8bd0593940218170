//! How fine-tuning moved each method away from its own starting point (start, dip, end, gain,
//! seeds that gained, wall time), and its table under each of `tables.md`'s tables.

use crate::curves::aggregate;
use crate::error::{Error, Result};
use crate::markdown::{fmt_summary, thousands};
use crate::runs::MethodRuns;
use crate::stats::{self, Quantile, Summary};
use std::fmt::Write as _;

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
    let band = aggregate(&runs.seeds)?;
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
        gain: stats::summarize(&gains, Quantile::Exact)?,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curves::Curve;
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
        assert!((a.gain.ci95 - 12.706_204_736).abs() < 1e-6, "{:?}", a.gain);
        let md = render_adaptation(&[a]);
        assert!(md.contains("| META | -10.00 | -12.00 (125) | -2.00 | -8.00 | 2.00 ± 12.71 | 2/2 | 4.0 |"), "{md}");
    }
}
