//! Our statistics against independent numbers from scipy / numpy.
//!
//! The numbers are in tests/reference/stats_reference.txt, written by
//! tests/reference/stats_reference.py (its docstring has the command to regenerate them). The
//! bootstrap cannot match numpy's RNG, so its properties are tested instead (bootstrap_* below).

use chrono_stats::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn reference() -> Vec<(String, Vec<Vec<f64>>)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/reference/stats_reference.txt");
    let text = std::fs::read_to_string(path).expect("reference data file");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut parts = l.split(';');
            let kind = parts.next().unwrap().to_string();
            let fields = parts
                .map(|f| f.split_whitespace().map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("{l}"))).collect())
                .collect();
            (kind, fields)
        })
        .collect()
}

fn cases(kind: &str) -> Vec<Vec<Vec<f64>>> {
    let v: Vec<_> = reference().into_iter().filter(|(k, _)| k == kind).map(|(_, f)| f).collect();
    assert!(!v.is_empty(), "no `{kind}` cases in the reference file");
    v
}

/// |got - want| <= atol + rtol * |want|, with a message naming the case.
fn close(got: f64, want: f64, rtol: f64, atol: f64, what: &str) {
    assert!(
        (got - want).abs() <= atol + rtol * want.abs(),
        "{what}: got {got:e}, scipy {want:e}, diff {:e} (rtol {rtol:e}, atol {atol:e})",
        (got - want).abs()
    );
}

#[test]
fn t_quantile_matches_scipy_ppf() {
    for f in cases("t_ppf") {
        let (p, df, want) = (f[0][0], f[1][0], f[2][0]);
        let got = student_t_quantile(p, df).unwrap();
        close(got, want, 1e-11, 1e-13, &format!("t.ppf({p}, {df})"));
    }
}

#[test]
fn t_quantile_975_df4_is_scipys() {
    // The number every 5-seed cell of the report's tables uses.
    close(student_t_quantile(0.975, 4.0).unwrap(), 2.7764451051977987, 1e-14, 0.0, "t.ppf(0.975, 4)");
}

#[test]
fn t_cdf_matches_scipy() {
    for f in cases("t_cdf") {
        let (t, df, want) = (f[0][0], f[1][0], f[2][0]);
        // Relative everywhere, so the far tails (down to 1e-200) count as much as the middle; a
        // subtraction `1/2 - I/2` in the tail once lost 7 digits at t = -6.5, df = 250.5.
        close(student_t_cdf(t, df).unwrap(), want, 1e-12, 0.0, &format!("t.cdf({t}, {df})"));
    }
}

#[test]
fn incomplete_beta_matches_scipy_betainc() {
    for f in cases("betainc") {
        let (a, b, x, want) = (f[0][0], f[0][1], f[0][2], f[1][0]);
        close(regularized_incomplete_beta(a, b, x).unwrap(), want, 1e-12, 1e-15, &format!("betainc({a}, {b}, {x})"));
    }
}

#[test]
fn ln_gamma_matches_scipy_gammaln() {
    for f in cases("gammaln") {
        let (x, want) = (f[0][0], f[1][0]);
        close(ln_gamma(x), want, 1e-13, 1e-14, &format!("gammaln({x})"));
    }
}

#[test]
fn mean_std_ci_match_numpy() {
    for f in cases("summary") {
        let (xs, want) = (&f[0], &f[1]);
        let s = summarize(xs, Quantile::Exact).unwrap();
        let what = format!("summary of {xs:?}");
        close(s.mean, want[0], 1e-13, 0.0, &what);
        close(s.std, want[1], 1e-12, 0.0, &what);
        close(s.ci95, want[2], 1e-11, 0.0, &what);
        close(t_ci95(xs).unwrap(), want[2], 1e-11, 0.0, &what);
    }
}

#[test]
fn iqm_matches_scipy_trim_mean() {
    for f in cases("iqm") {
        let (xs, want) = (&f[0], f[1][0]);
        close(iqm(xs).unwrap(), want, 1e-13, 1e-13, &format!("trim_mean({xs:?}, 0.25)"));
    }
}

#[test]
fn welch_matches_scipy_ttest_ind() {
    for f in cases("welch") {
        let (xs, ys, want) = (&f[0], &f[1], &f[2]);
        let w = welch_t_test(xs, ys).unwrap();
        let what = format!("ttest_ind({xs:?}, {ys:?}, equal_var=False)");
        close(w.t, want[0], 1e-11, 1e-13, &what);
        close(w.df, want[1], 1e-11, 0.0, &what);
        close(w.p, want[2], 1e-10, 0.0, &what);
    }
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

#[test]
fn bootstrap_is_deterministic_for_a_seed() {
    let strata = vec![vec![-37.0, -39.5, -36.2, -41.0, -38.8], vec![-38.1, -40.2, -35.9, -37.7, -42.3]];
    let a = stratified_bootstrap_iqm(&strata, 2000, &mut rng(7)).unwrap();
    let b = stratified_bootstrap_iqm(&strata, 2000, &mut rng(7)).unwrap();
    assert_eq!(a, b);
    let c = stratified_bootstrap_iqm(&strata, 2000, &mut rng(8)).unwrap();
    assert_ne!((a.lo, a.hi), (c.lo, c.hi), "a different seed should move the interval a little");
}

#[test]
fn bootstrap_contains_the_iqm() {
    let strata = vec![vec![-37.0, -39.5, -36.2, -41.0, -38.8], vec![-52.1, -48.2, -55.9, -50.7, -49.3]];
    let ci = stratified_bootstrap_iqm(&strata, 5000, &mut rng(1)).unwrap();
    let pooled: Vec<f64> = strata.concat();
    assert_eq!(ci.point, iqm(&pooled).unwrap());
    assert!(ci.lo < ci.point && ci.point < ci.hi, "{ci:?}");
    // Inside the range of the data.
    assert!(ci.lo >= -55.9 && ci.hi <= -36.2, "{ci:?}");
}

#[test]
fn bootstrap_shrinks_with_more_runs() {
    // The same distribution, 5 runs vs 40 runs per task: the interval must be clearly narrower.
    let base = [-37.0, -39.5, -36.2, -41.0, -38.8];
    let few = vec![base.to_vec()];
    let many = vec![base.iter().cycle().take(40).enumerate().map(|(i, x)| x + 0.01 * i as f64).collect::<Vec<_>>()];
    let a = stratified_bootstrap_iqm(&few, 5000, &mut rng(3)).unwrap();
    let b = stratified_bootstrap_iqm(&many, 5000, &mut rng(3)).unwrap();
    assert!(b.hi - b.lo < 0.6 * (a.hi - a.lo), "5 runs: {a:?}, 40 runs: {b:?}");
}

#[test]
fn bootstrap_of_identical_runs_equals_the_point() {
    let ci = stratified_bootstrap_iqm(&[vec![-44.21; 5]], 1000, &mut rng(0)).unwrap();
    assert_eq!((ci.lo, ci.point, ci.hi), (-44.21, -44.21, -44.21));
}

#[test]
fn bootstrap_is_stratified() {
    // Two tasks with far-apart scores: a stratified resample always keeps 5 runs of each task, so
    // the pooled IQM stays between them and never collapses onto one task (an unstratified
    // bootstrap over the 10 pooled runs would sometimes draw 8 of one task).
    let strata = vec![vec![0.0; 5], vec![100.0; 5]];
    let ci = stratified_bootstrap_iqm(&strata, 2000, &mut rng(5)).unwrap();
    assert_eq!((ci.lo, ci.point, ci.hi), (50.0, 50.0, 50.0));
}

#[test]
fn t_cdf_small_tail_with_large_df_keeps_its_digits() {
    // Regression: the first version computed this tail as 1/2 - I_{t²/(df+t²)}(1/2, df/2)/2 whenever
    // t² < df and lost 7 digits to cancellation. scipy.stats.t.cdf(-6.5, 250.5) (mpmath agrees).
    close(student_t_cdf(-6.5, 250.5).unwrap(), 2.1561343679284668e-10, 1e-12, 0.0, "t.cdf(-6.5, 250.5)");
}
