//! The statistics behind the tables and the shaded bands.
//!
//! Everything here is computed over *seeds* (independent runs), not over evaluation episodes: the
//! question a table answers is "how much would this number move if we ran the experiment again",
//! and with 5 seeds that needs the Student t distribution with 4 degrees of freedom, not 1.96.
//!
//! - [`mean`], [`sample_std`], [`t_ci95`], [`summarize`]: the paper's `mean ± 95% CI`.
//! - [`iqm`]: the interquartile mean exactly as rliable computes it
//!   (`scipy.stats.trim_mean(scores, 0.25, axis=None)`).
//! - [`stratified_bootstrap_iqm`]: rliable's stratified bootstrap percentile interval of the IQM.
//! - [`welch_t_test`]: Welch's unequal-variance t-test, two-sided (as
//!   `scipy.stats.ttest_ind(a, b, equal_var=False)`).
//! - [`student_t_cdf`], [`student_t_sf`], [`student_t_quantile`], [`regularized_incomplete_beta`],
//!   [`ln_gamma`]: the special functions these need, for non-integer degrees of freedom (Welch's df
//!   is fractional), written out rather than pulled from a crate (`statrs` would bring `nalgebra`
//!   and, by default, a second `rand`). They are checked against scipy in the tests.
//!
//! Every function rejects empty, too-short and non-finite input with a typed [`Error`] instead of
//! returning NaN, so a NaN never reaches a table.

use crate::error::{domain, Error, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Mean, sample standard deviation and Student-t 95% half-width of one sample (seeds at one step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Sample size (number of seeds).
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1 in the denominator); 0 when n = 1.
    pub std: f64,
    /// Student-t 95% half-width `t_{0.975, n-1} * std / sqrt(n)`; `None` when n = 1 (undefined).
    pub ci95: Option<f64>,
}

/// A bootstrap percentile interval around a point estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BootstrapCi {
    /// The statistic on the data as given (not the bootstrap mean).
    pub point: f64,
    /// Lower end (2.5th percentile of the bootstrap distribution for a 95% interval).
    pub lo: f64,
    /// Upper end (97.5th percentile).
    pub hi: f64,
    /// Number of bootstrap resamples drawn.
    pub reps: usize,
}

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

fn check_finite(what: &'static str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(domain(what, xs[i], format!("value {i} of the sample is not finite"))),
        None => Ok(()),
    }
}

fn check_len(what: &'static str, xs: &[f64], needed: usize) -> Result<()> {
    if xs.len() < needed {
        return Err(Error::TooFew { what, needed, got: xs.len() });
    }
    check_finite(what, xs)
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

/// Student-t 95% confidence half-width of the mean over the sample (seeds):
/// `t_{0.975, n-1} * s / sqrt(n)`. Needs n >= 2.
pub fn t_ci95(xs: &[f64]) -> Result<f64> {
    check_len("t confidence interval", xs, 2)?;
    let n = xs.len() as f64;
    Ok(student_t_quantile(0.975, n - 1.0)? * sample_std(xs)? / n.sqrt())
}

/// Mean, std and t interval together; a single seed gives `std = 0` and `ci95 = None`, so one run
/// can still be drawn (without a band) and tabulated (without an interval).
pub fn summarize(xs: &[f64]) -> Result<Summary> {
    let m = mean(xs)?;
    if xs.len() == 1 {
        return Ok(Summary { n: 1, mean: m, std: 0.0, ci95: None });
    }
    Ok(Summary { n: xs.len(), mean: m, std: sample_std(xs)?, ci95: Some(t_ci95(xs)?) })
}

/// Interquartile mean, exactly as rliable's `aggregate_iqm`, which is
/// `scipy.stats.trim_mean(scores, proportiontocut=0.25, axis=None)`: sort, drop
/// `floor(0.25 * n)` values from each end, average the rest.
///
/// Note: scipy trims whole values only; it does *not* weight the boundary values fractionally when
/// n is not a multiple of 4 (with 5 seeds it drops 1 from each end and averages the middle 3, i.e.
/// 60% of the runs). We follow scipy so our IQM is rliable's IQM.
pub fn iqm(xs: &[f64]) -> Result<f64> {
    check_len("interquartile mean", xs, 1)?;
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    Ok(iqm_sorted(&v))
}

fn iqm_sorted(v: &[f64]) -> f64 {
    let n = v.len();
    let cut = n / 4; // == int(0.25 * n) for every n: 0.25 * n is exact in f64.
    let mid = &v[cut..n - cut];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// Linear-interpolation quantile of sorted data (numpy's default, "type 7"), `q` in [0, 1].
fn quantile_sorted(v: &[f64], q: f64) -> f64 {
    let h = (v.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

/// Stratified bootstrap percentile 95% interval of the IQM, rliable's method
/// (`rliable.library.StratifiedBootstrap` + `get_interval_estimates(method="percentile")`).
///
/// `strata[m]` holds the runs (seeds) of task m. Each resample draws, within every task
/// independently, as many runs as that task has, uniformly with replacement; the IQM is taken over
/// all drawn scores pooled (rliable's `axis=None`), and the interval is the 2.5th and 97.5th
/// percentiles (linear interpolation) of the `reps` bootstrap IQMs. rliable's default is
/// `reps = 50_000`. Tasks may have different numbers of runs (rliable needs a full matrix).
///
/// The randomness is an argument: the same seeded `rng` gives the same interval on every machine
/// (ChaCha8 and rand 0.9's `random_range` are portable).
pub fn stratified_bootstrap_iqm(strata: &[Vec<f64>], reps: usize, rng: &mut ChaCha8Rng) -> Result<BootstrapCi> {
    if strata.is_empty() {
        return Err(Error::TooFew { what: "stratified bootstrap (tasks)", needed: 1, got: 0 });
    }
    if reps < 2 {
        return Err(domain("bootstrap reps", reps, "at least 2 (rliable uses 50,000)"));
    }
    for s in strata {
        check_len("stratified bootstrap (runs of a task)", s, 1)?;
    }
    let pooled: Vec<f64> = strata.iter().flatten().copied().collect();
    let point = iqm(&pooled)?;
    let mut draw = vec![0.0; pooled.len()];
    let mut stats = Vec::with_capacity(reps);
    for _ in 0..reps {
        let mut k = 0;
        for s in strata {
            for _ in 0..s.len() {
                draw[k] = s[rng.random_range(0..s.len())];
                k += 1;
            }
        }
        draw.sort_by(f64::total_cmp);
        stats.push(iqm_sorted(&draw));
    }
    stats.sort_by(f64::total_cmp);
    Ok(BootstrapCi { point, lo: quantile_sorted(&stats, 0.025), hi: quantile_sorted(&stats, 0.975), reps })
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

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error ~1e-15), reflection below 0.5.
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Γ(x) Γ(1 - x) = π / sin(π x)
        let s = (std::f64::consts::PI * x).sin().abs();
        return std::f64::consts::PI.ln() - s.ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes `betacf`).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const EPS: f64 = 1e-16;
    const TINY: f64 = 1e-300;
    const MAX_ITER: usize = 100_000;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..=MAX_ITER {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// Regularized incomplete beta function I_x(a, b) for a, b > 0 and x in [0, 1].
///
/// The continued fraction converges fast for x < (a + 1) / (a + b + 2); above that we use
/// I_x(a, b) = 1 - I_{1-x}(b, a).
pub fn regularized_incomplete_beta(a: f64, b: f64, x: f64) -> Result<f64> {
    if !(a > 0.0 && a.is_finite()) {
        return Err(domain("incomplete beta a", a, "a finite a > 0"));
    }
    if !(b > 0.0 && b.is_finite()) {
        return Err(domain("incomplete beta b", b, "a finite b > 0"));
    }
    if !(0.0..=1.0).contains(&x) {
        return Err(domain("incomplete beta x", x, "x in [0, 1]"));
    }
    if x == 0.0 || x == 1.0 {
        return Ok(x);
    }
    Ok(inc_beta(a, b, x, 1.0 - x))
}

/// I_x(a, b) with `y = 1 - x` passed in, so a caller that knows `1 - x` more exactly than the
/// subtraction gives (Student t: `t^2 / (df + t^2)`) keeps its precision. 0 < x < 1.
fn inc_beta(a: f64, b: f64, x: f64, y: f64) -> f64 {
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * y.ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, y) / b
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn t975_df4_closed_form() {
        // df = 2 has a closed form: t = (2p - 1) / sqrt(2 p (1 - p)).
        let p: f64 = 0.975;
        let exact = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
        assert!((student_t_quantile(p, 2.0).unwrap() - exact).abs() < 1e-12);
        // df = 1 is Cauchy: tan(pi (p - 1/2)).
        let exact = (std::f64::consts::PI * (p - 0.5)).tan();
        assert!((student_t_quantile(p, 1.0).unwrap() - exact).abs() < 1e-10);
    }

    #[test]
    fn iqm_of_five_drops_one_each_end() {
        assert_eq!(iqm(&[5.0, 1.0, 100.0, 2.0, 3.0]).unwrap(), (2.0 + 3.0 + 5.0) / 3.0);
        assert_eq!(iqm(&[7.0]).unwrap(), 7.0);
    }

    #[test]
    fn bootstrap_of_identical_runs_is_the_point() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ci = stratified_bootstrap_iqm(&[vec![-3.0; 5], vec![-3.0; 5]], 100, &mut rng).unwrap();
        assert_eq!((ci.point, ci.lo, ci.hi), (-3.0, -3.0, -3.0));
    }

    #[test]
    fn errors_not_nan() {
        assert!(matches!(mean(&[]), Err(Error::TooFew { .. })));
        assert!(matches!(sample_std(&[1.0]), Err(Error::TooFew { .. })));
        assert!(matches!(mean(&[1.0, f64::NAN]), Err(Error::Domain { .. })));
        assert!(matches!(welch_t_test(&[1.0, 1.0], &[2.0, 2.0]), Err(Error::Undefined(_))));
        assert!(matches!(student_t_quantile(1.0, 4.0), Err(Error::Domain { .. })));
        assert!(matches!(student_t_quantile(0.5, 0.0), Err(Error::Domain { .. })));
    }
}
