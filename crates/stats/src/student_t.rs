//! Student's t distribution for any real df > 0, and the tabulated 97.5% quantile.

use crate::error::{domain, Result};
use crate::special::inc_beta;

fn check_df(df: f64) -> Result<()> {
    if df > 0.0 && !df.is_nan() {
        Ok(())
    } else {
        Err(domain("degrees of freedom", df, "df > 0"))
    }
}

/// Survival function of Student's t, `P(T_df > t)`, for any real df > 0.
///
/// `P(T > |t|) = I_x(df/2, 1/2) / 2` with `x = df / (df + t^2)` and `1 - x = t^2 / (df + t^2)` both
/// formed directly; the incomplete beta picks the side of its continued fraction that converges,
/// so the small tail is computed without cancellation (e.g. `P(T_250.5 < -6.5) = 2.156e-10` to
/// full precision, where `1/2 - I_{1-x}(1/2, df/2) / 2` would lose 7 digits).
pub fn student_t_sf(t: f64, df: f64) -> Result<f64> {
    check_df(df)?;
    if t.is_nan() {
        return Err(domain("t", t, "a number"));
    }
    if t.is_infinite() {
        return Ok(if t > 0.0 { 0.0 } else { 1.0 });
    }
    if df.is_infinite() {
        return Err(domain("degrees of freedom", df, "finite df"));
    }
    if t == 0.0 {
        return Ok(0.5);
    }
    let t2 = t * t;
    if t2.is_infinite() {
        return Ok(if t > 0.0 { 0.0 } else { 1.0 });
    }
    let (x, y) = (df / (df + t2), t2 / (df + t2));
    let upper = 0.5 * inc_beta(0.5 * df, 0.5, x, y);
    Ok(if t > 0.0 { upper } else { 1.0 - upper })
}

/// Cumulative distribution function of Student's t, `P(T_df <= t)`, for any real df > 0.
pub fn student_t_cdf(t: f64, df: f64) -> Result<f64> {
    student_t_sf(-t, df)
}

/// Quantile (inverse CDF) of Student's t: the `t` with `P(T_df <= t) = p`, p in (0, 1), df > 0
/// (`scipy.stats.t.ppf(p, df)`).
///
/// Solved by bisection on the survival function until the bracket stops shrinking in f64, so the
/// result is as exact as the CDF (it agrees with scipy to 1e-12 relative or better over the tested
/// p and df); e.g. `t_{0.975, 4} = 2.7764451051977987`.
pub fn student_t_quantile(p: f64, df: f64) -> Result<f64> {
    check_df(df)?;
    if !(p > 0.0 && p < 1.0) {
        return Err(domain("probability", p, "p in (0, 1)"));
    }
    if p == 0.5 {
        return Ok(0.0);
    }
    // Upper-tail mass; solve sf(t) = q for t > 0 and mirror.
    let (q, sign) = if p > 0.5 { (1.0 - p, 1.0) } else { (p, -1.0) };
    let mut lo = 0.0_f64;
    let mut hi = 1.0_f64;
    while student_t_sf(hi, df)? > q {
        lo = hi;
        hi *= 2.0;
        if !hi.is_finite() {
            return Err(domain("probability", p, "a quantile below f64::MAX"));
        }
    }
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if student_t_sf(mid, df)? > q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(sign * 0.5 * (lo + hi))
}

/// `t_{0.975, df}` for df = 1..=30, `scipy.stats.t.ppf(0.975, df)` rounded to 4 decimals.
const T975_TABLE: [f64; 30] = [
    12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281, 2.2010, 2.1788, 2.1604, 2.1448,
    2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860, 2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484,
    2.0452, 2.0423,
];

/// The standard normal's 97.5% quantile, `scipy.stats.norm.ppf(0.975)`.
const Z975: f64 = 1.959963984540054;

/// Two-sided 95% quantile of Student's t with `df` degrees of freedom (`t_{0.975, df}`), as the
/// evaluation summaries (the training CSVs' `ci95`, `references.csv`) are written with it: the
/// 4-decimal table up to df = 30, then the Cornish-Fisher expansion, which is within 1e-4 of the
/// exact value from df = 30 on. NaN for df = 0.
///
/// It is not the exact quantile ([`student_t_quantile`] is; the two differ by at most 5e-5, which
/// a test pins) because the bits of every evaluation summary written so far, which
/// tests/digests.rs pins, were computed with it.
pub fn t975(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975_TABLE[df - 1],
        _ => {
            let z = Z975;
            let n = df as f64;
            let z3 = z * z * z;
            let z5 = z3 * z * z;
            z + (z3 + z) / (4.0 * n) + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * n * n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_closed_forms() {
        // df = 2 has a closed form: t = (2p - 1) / sqrt(2 p (1 - p)).
        let p: f64 = 0.975;
        let exact = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
        assert!((student_t_quantile(p, 2.0).unwrap() - exact).abs() < 1e-12);
        // df = 1 is Cauchy: tan(pi (p - 1/2)).
        let exact = (std::f64::consts::PI * (p - 0.5)).tan();
        assert!((student_t_quantile(p, 1.0).unwrap() - exact).abs() < 1e-10);
    }

    #[test]
    fn t975_against_tabulated_values() {
        // scipy.stats.t.ppf(0.975, df) for df = 1, 4, 10, 30, 31, 99, 1000.
        for (df, want) in [(1, 12.7062), (4, 2.7764), (10, 2.2281), (30, 2.0423)] {
            assert_eq!(t975(df), want, "df {df}");
        }
        for (df, want) in [(31, 2.0395134463964077), (99, 1.9842169515086827), (1000, 1.9623390808264074)] {
            assert!((t975(df) - want).abs() < 1e-4, "df {df}: {}", t975(df));
        }
        assert!(t975(0).is_nan());
    }

    #[test]
    fn t975_is_the_exact_quantile_to_table_precision() {
        // The table is the exact quantile rounded to 4 decimals (|error| <= 5e-5); Cornish-Fisher
        // beyond df = 30 is within 1e-4.
        for df in 1..=30 {
            let exact = student_t_quantile(0.975, df as f64).unwrap();
            assert!((t975(df) - exact).abs() <= 5e-5 + 1e-12, "df {df}: table {} exact {exact}", t975(df));
        }
        for df in [31, 40, 60, 120, 500, 10_000] {
            let exact = student_t_quantile(0.975, df as f64).unwrap();
            assert!((t975(df) - exact).abs() < 1e-4, "df {df}: expansion {} exact {exact}", t975(df));
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(student_t_quantile(1.0, 4.0).is_err());
        assert!(student_t_quantile(0.5, 0.0).is_err());
        assert!(student_t_sf(f64::NAN, 4.0).is_err());
        assert_eq!(student_t_sf(0.0, 4.0), Ok(0.5));
    }
}
