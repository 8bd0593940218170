//! The Student-t summary of a sample: mean, sample standard deviation and the half-width of the
//! 95% interval of the mean, and the pooling of several summaries into one.
//!
//! The same summary serves the evaluation returns of a run (one sample per episode) and the
//! report's tables (one sample per seed); they differ only in the [`Quantile`] of t they use.

use crate::error::{check_len, Error, Result};
use crate::student_t::{student_t_quantile, t975};

/// Which `t_{0.975, df}` a 95% interval is built with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantile {
    /// [`student_t_quantile`]`(0.975, df)`, exact to f64: the report's intervals over seeds
    /// (checked against scipy to 1e-11).
    Exact,
    /// [`t975`]: the 4-decimal table (Cornish-Fisher beyond df = 30): the evaluation summaries
    /// over episodes that runs write, whose bits tests/digests.rs pins. Within 5e-5 of `Exact`.
    Table,
}

impl Quantile {
    /// `t_{0.975, df}` for df >= 1.
    pub fn t975(self, df: usize) -> Result<f64> {
        if df == 0 {
            return Err(Error::TooFew { what: "t quantile (degrees of freedom)", needed: 1, got: 0 });
        }
        match self {
            Quantile::Exact => student_t_quantile(0.975, df as f64),
            Quantile::Table => Ok(t975(df)),
        }
    }
}

/// Mean and 95% interval of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1 in the denominator); 0 for n < 2.
    pub std: f64,
    /// Half-width of the Student-t 95% interval of the mean, `t_{0.975, n-1} * std / sqrt(n)`;
    /// 0 for n < 2, where it is undefined ([`Summary::interval`] says so).
    pub ci95: f64,
}

impl Summary {
    /// The summary of a sample of `n` with this mean and standard deviation, its interval built
    /// with `quantile`. `std` is taken as 0 when n < 2.
    pub fn from_moments(n: usize, mean: f64, std: f64, quantile: Quantile) -> Result<Summary> {
        if n == 0 {
            return Err(Error::TooFew { what: "summary", needed: 1, got: 0 });
        }
        if n < 2 {
            return Ok(Summary { n, mean, std: 0.0, ci95: 0.0 });
        }
        Ok(Summary { n, mean, std, ci95: quantile.t975(n - 1)? * std / (n as f64).sqrt() })
    }

    /// The half-width of the 95% interval, or `None` when it is undefined (n < 2), so a table can
    /// say "1 seed" instead of printing ± 0.
    pub fn interval(&self) -> Option<f64> {
        (self.n >= 2).then_some(self.ci95)
    }
}

/// Arithmetic mean of a non-empty, finite sample.
pub fn mean(xs: &[f64]) -> Result<f64> {
    check_len("mean", xs, 1)?;
    Ok(xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Sample standard deviation (Bessel-corrected, `ddof = 1`), two-pass for accuracy.
pub fn sample_std(xs: &[f64]) -> Result<f64> {
    check_len("sample standard deviation", xs, 2)?;
    let m = mean(xs)?;
    let ss: f64 = xs.iter().map(|x| (x - m) * (x - m)).sum();
    Ok((ss / (xs.len() as f64 - 1.0)).sqrt())
}

/// Exact Student-t 95% confidence half-width of the mean, `t_{0.975, n-1} * s / sqrt(n)`.
/// Needs n >= 2.
pub fn t_ci95(xs: &[f64]) -> Result<f64> {
    check_len("t confidence interval", xs, 2)?;
    Ok(summarize(xs, Quantile::Exact)?.ci95)
}

/// Mean, std and t interval of a non-empty, finite sample; a single value gives `std = 0` and
/// no interval, so one run can still be drawn (without a band) and tabulated (without an interval).
pub fn summarize(xs: &[f64], quantile: Quantile) -> Result<Summary> {
    let m = mean(xs)?;
    let std = if xs.len() < 2 { 0.0 } else { sample_std(xs)? };
    Summary::from_moments(xs.len(), m, std, quantile)
}

/// Pool summaries of disjoint samples (equal or unequal sizes) into the summary of their union,
/// as if all values were one sample: `n = sum n_i`, the n-weighted mean, and the sum of squares
/// `sum (n_i - 1) s_i^2 + n_i (mean_i - mean)^2` over `n - 1`. Equal to [`summarize`] of the
/// concatenated samples up to rounding.
pub fn pool(parts: &[Summary], quantile: Quantile) -> Result<Summary> {
    if parts.is_empty() {
        return Err(Error::TooFew { what: "pooled summary (parts)", needed: 1, got: 0 });
    }
    for p in parts {
        if p.n == 0 {
            return Err(Error::TooFew { what: "pooled summary (values of a part)", needed: 1, got: 0 });
        }
        crate::error::check_finite("pooled summary (mean and std of a part)", &[p.mean, p.std])?;
    }
    let n: usize = parts.iter().map(|p| p.n).sum();
    let mean = parts.iter().map(|p| p.mean * p.n as f64).sum::<f64>() / n as f64;
    let ss: f64 =
        parts.iter().map(|p| (p.n as f64 - 1.0) * p.std * p.std + p.n as f64 * (p.mean - mean) * (p.mean - mean)).sum();
    let std = if n > 1 { (ss / (n as f64 - 1.0)).sqrt() } else { 0.0 };
    Summary::from_moments(n, mean, std, quantile)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn summary_against_hand_numbers() {
        // numpy: x = [1, 2, 3, 4, 10]; mean 4.0, std(ddof=1) = 3.5355339059327378,
        // ci = 2.7764 * 3.5355 / sqrt(5) = 4.38995... with the table.
        let s = summarize(&[1.0, 2.0, 3.0, 4.0, 10.0], Quantile::Table).unwrap();
        assert_eq!(s.mean, 4.0);
        assert!((s.std - 3.5355339059327378).abs() < 1e-12);
        assert_eq!(s.ci95, 2.7764 * s.std / 5f64.sqrt());
        let e = summarize(&[1.0, 2.0, 3.0, 4.0, 10.0], Quantile::Exact).unwrap();
        assert_eq!((e.n, e.mean, e.std), (s.n, s.mean, s.std));
        assert!((e.ci95 - 2.7764451051977987 * s.std / 5f64.sqrt()).abs() < 1e-12);
        let one = summarize(&[3.0], Quantile::Exact).unwrap();
        assert_eq!((one.n, one.mean, one.std, one.ci95, one.interval()), (1, 3.0, 0.0, 0.0, None));
        assert_eq!(s.interval(), Some(s.ci95));
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn pooling_equals_summarizing_the_concatenated_samples() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for case in 0..50 {
            // 1 to 6 parts of 1 to 40 values each (unequal sizes, single-value parts included).
            let parts: Vec<Vec<f64>> = (0..rng.random_range(1..=6))
                .map(|_| (0..rng.random_range(1..=40)).map(|_| rng.random_range(-120.0..-10.0)).collect())
                .collect();
            let all: Vec<f64> = parts.concat();
            for q in [Quantile::Table, Quantile::Exact] {
                let summaries: Vec<Summary> = parts.iter().map(|p| summarize(p, q).unwrap()).collect();
                let got = pool(&summaries, q).unwrap();
                let want = summarize(&all, q).unwrap();
                assert_eq!(got.n, want.n, "case {case}");
                assert!(close(got.mean, want.mean), "case {case}: mean {} vs {}", got.mean, want.mean);
                assert!(close(got.std, want.std), "case {case}: std {} vs {}", got.std, want.std);
                assert!(close(got.ci95, want.ci95), "case {case}: ci95 {} vs {}", got.ci95, want.ci95);
            }
        }
    }

    #[test]
    fn pooling_equal_parts_uses_all_episodes_as_one_sample() {
        // Two tasks of 3 episodes: [1, 2, 3] and [5, 6, 7] pool to n = 6, mean 4,
        // std(ddof=1) of [1, 2, 3, 5, 6, 7] = sqrt(28 / 5), interval with t_{0.975, 5} = 2.5706.
        let a = summarize(&[1.0, 2.0, 3.0], Quantile::Table).unwrap();
        let b = summarize(&[5.0, 6.0, 7.0], Quantile::Table).unwrap();
        let p = pool(&[a, b], Quantile::Table).unwrap();
        assert_eq!((p.n, p.mean), (6, 4.0));
        assert!((p.std - (28.0f64 / 5.0).sqrt()).abs() < 1e-14);
        assert!((p.ci95 - 2.5706 * p.std / 6f64.sqrt()).abs() < 1e-14);
        // One part is that part.
        assert_eq!(pool(&[a], Quantile::Table).unwrap(), a);
    }

    #[test]
    fn errors_not_nan() {
        assert!(matches!(mean(&[]), Err(Error::TooFew { .. })));
        assert!(matches!(summarize(&[], Quantile::Table), Err(Error::TooFew { .. })));
        assert!(matches!(sample_std(&[1.0]), Err(Error::TooFew { .. })));
        assert!(matches!(mean(&[1.0, f64::NAN]), Err(Error::Domain { .. })));
        assert!(matches!(summarize(&[1.0, f64::INFINITY], Quantile::Exact), Err(Error::Domain { .. })));
        assert!(matches!(pool(&[], Quantile::Table), Err(Error::TooFew { .. })));
        let bad = Summary { n: 3, mean: f64::NAN, std: 1.0, ci95: 1.0 };
        assert!(matches!(pool(&[bad], Quantile::Table), Err(Error::Domain { .. })));
        let empty = Summary { n: 0, mean: 0.0, std: 0.0, ci95: 0.0 };
        assert!(matches!(pool(&[empty], Quantile::Table), Err(Error::TooFew { .. })));
    }
}
