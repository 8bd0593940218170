//! The summary of evaluation returns: chrono-stats' Student-t summary over episodes, its interval
//! built with the tabulated quantile ([`chrono_stats::Quantile::Table`]) that every evaluation
//! summary a run writes uses.

pub use chrono_stats::{pool, t975, Quantile, Summary};

use crate::error::Result;

/// The evaluation summary of the returns `xs` (an error when there are none).
///
/// A non-finite return gives a NaN mean, std and interval instead of an error: the reporter that
/// writes the summary is where a run stops on it, naming the evaluation point and keeping the last
/// finite state.
pub fn try_summarize(xs: &[f64]) -> Result<Summary> {
    if xs.iter().any(|x| !x.is_finite()) {
        return Ok(Summary { n: xs.len(), mean: f64::NAN, std: f64::NAN, ci95: f64::NAN });
    }
    Ok(chrono_stats::summarize(xs, Quantile::Table)?)
}

/// [`try_summarize`] of a sample known to be non-empty.
///
/// # Panics
/// On an empty sample.
pub fn summarize(xs: &[f64]) -> Summary {
    match try_summarize(xs) {
        Ok(s) => s,
        Err(e) => panic!("summary of evaluation returns: {e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluation_summaries_use_the_table() {
        // numpy: x = [1, 2, 3, 4, 10]; std(ddof=1) = 3.5355339059327378; t_{0.975,4} = 2.7764.
        let s = summarize(&[1.0, 2.0, 3.0, 4.0, 10.0]);
        assert_eq!((s.n, s.mean), (5, 4.0));
        assert!((s.std - 3.5355339059327378).abs() < 1e-12);
        assert_eq!(s.ci95, 2.7764 * s.std / 5f64.sqrt());
        assert_eq!(summarize(&[3.0]).ci95, 0.0);
    }

    #[test]
    fn a_non_finite_return_is_a_nan_summary_and_no_returns_an_error() {
        let s = try_summarize(&[1.0, f64::NAN, 2.0]).unwrap();
        assert!(s.mean.is_nan() && s.ci95.is_nan());
        assert!(try_summarize(&[1.0, f64::NEG_INFINITY]).unwrap().mean.is_nan());
        assert!(matches!(try_summarize(&[]), Err(crate::Error::Stats(_))));
    }
}
