//! The interquartile mean and rliable's stratified bootstrap interval of it: the aggregate that
//! few seeds call for (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice").

use crate::error::{check_len, domain, Error, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn iqm_of_five_drops_one_each_end() {
        assert_eq!(iqm(&[5.0, 1.0, 100.0, 2.0, 3.0]).unwrap(), (2.0 + 3.0 + 5.0) / 3.0);
        assert_eq!(iqm(&[7.0]).unwrap(), 7.0);
    }

    #[test]
    fn quantile_interpolates_like_numpy() {
        // numpy.quantile([1, 2, 3, 4], 0.5) = 2.5, (…, 0.25) = 1.75.
        assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
        assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.25), 1.75);
    }

    #[test]
    fn bootstrap_of_identical_runs_is_the_point() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ci = stratified_bootstrap_iqm(&[vec![-3.0; 5], vec![-3.0; 5]], 100, &mut rng).unwrap();
        assert_eq!((ci.point, ci.lo, ci.hi), (-3.0, -3.0, -3.0));
        assert!(stratified_bootstrap_iqm(&[], 100, &mut rng).is_err());
        assert!(stratified_bootstrap_iqm(&[vec![1.0]], 1, &mut rng).is_err());
    }
}
