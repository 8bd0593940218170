//! Welch's unequal-variance t-test of two means.

use crate::error::{check_len, Error, Result};
use crate::student_t::student_t_sf;
use crate::summary::{mean, sample_std};

/// Result of Welch's two-sided t-test of `mean(a) == mean(b)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welch {
    /// t statistic, `(mean(a) - mean(b)) / sqrt(var(a)/n_a + var(b)/n_b)`; positive when a is larger.
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom (fractional).
    pub df: f64,
    /// Two-sided p-value, `P(|T_df| >= |t|)`.
    pub p: f64,
}

/// Welch's unequal-variance t-test, two-sided, as `scipy.stats.ttest_ind(a, b, equal_var=False)`.
///
/// Needs at least 2 values in each sample; errors (instead of scipy's NaN) when both samples are
/// constant, where t is 0/0.
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Result<Welch> {
    check_len("Welch's t-test (first sample)", a, 2)?;
    check_len("Welch's t-test (second sample)", b, 2)?;
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (sa, sb) = (sample_std(a)?, sample_std(b)?);
    let (va, vb) = (sa * sa / na, sb * sb / nb);
    let se2 = va + vb;
    if se2 <= 0.0 {
        return Err(Error::Undefined("Welch's t-test: both samples are constant (zero variance)".into()));
    }
    let t = (mean(a)? - mean(b)?) / se2.sqrt();
    let df = se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let p = (2.0 * student_t_sf(t.abs(), df)?).min(1.0);
    Ok(Welch { t, df, p })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_samples_and_short_samples_are_errors() {
        assert!(matches!(welch_t_test(&[1.0, 1.0], &[2.0, 2.0]), Err(Error::Undefined(_))));
        assert!(matches!(welch_t_test(&[1.0], &[2.0, 3.0]), Err(Error::TooFew { .. })));
    }

    #[test]
    fn symmetric_in_sign() {
        let (a, b) = ([1.0, 2.0, 4.0], [3.0, 5.0, 6.0, 9.0]);
        let (x, y) = (welch_t_test(&a, &b).unwrap(), welch_t_test(&b, &a).unwrap());
        assert_eq!((x.t, x.df, x.p), (-y.t, y.df, y.p));
        assert!(x.t < 0.0 && x.p > 0.0 && x.p < 1.0);
    }
}
