//! Running statistics for MAPPO's normalizations: per-feature mean and variance merged batch
//! by batch (Chan, Golub and LeVeque's parallel form of Welford's update) in `f64`, so the
//! statistics of a run do not depend on how many rows came at once beyond the fixed order the
//! batches arrive in, and round-trip through the learner's bytes exactly.
//!
//! Two users: the observation normalizer (each feature of the joint observation, updated from
//! every step of every rollout, applied to the actor's and the value's inputs) and the value
//! normalizer (each value head's returns, updated once per rollout; the value predicts
//! returns in these units).

/// Added to a variance before its square root: a feature that never varies (a constant, or a
/// normalizer that has seen one row) is divided by `1e-4`, not by zero.
pub const VAR_EPS: f64 = 1e-8;

/// Running mean and variance of `dim` features over every row merged so far.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningStats {
    /// Rows merged.
    pub count: u64,
    /// Per-feature mean.
    pub mean: Vec<f64>,
    /// Per-feature sum of squared deviations from the mean (`var = m2 / count`).
    pub m2: Vec<f64>,
}

impl RunningStats {
    /// No rows yet: mean 0, variance 1 (the identity normalization).
    pub fn new(dim: usize) -> Self {
        RunningStats { count: 0, mean: vec![0.0; dim], m2: vec![0.0; dim] }
    }

    /// Features per row.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The population variance of feature `j` (1 before any row).
    pub fn var(&self, j: usize) -> f64 {
        if self.count == 0 {
            1.0
        } else {
            self.m2[j] / self.count as f64
        }
    }

    /// `sqrt(var + VAR_EPS)` of feature `j`.
    pub fn std(&self, j: usize) -> f64 {
        (self.var(j) + VAR_EPS).sqrt()
    }

    /// Merge the rows of `rows` (row-major, `dim` floats each) into the statistics. The
    /// batch's own mean and squared deviations are summed in row order in two passes (exact
    /// enough where one pass of sums of squares would cancel), then merged with Chan et al.'s
    /// update: `delta = mean_b - mean`, `mean += delta * n_b / n`, `m2 += m2_b + delta^2 n_a
    /// n_b / n`.
    pub fn merge_rows(&mut self, rows: &[f32]) {
        let dim = self.dim();
        if dim == 0 || rows.is_empty() {
            return;
        }
        assert!(rows.len().is_multiple_of(dim), "merge_rows: rows of {dim} floats");
        let nb = rows.len() / dim;
        let mut mean_b = vec![0f64; dim];
        for r in rows.chunks_exact(dim) {
            for (m, &x) in mean_b.iter_mut().zip(r) {
                *m += x as f64;
            }
        }
        mean_b.iter_mut().for_each(|m| *m /= nb as f64);
        let mut m2_b = vec![0f64; dim];
        for r in rows.chunks_exact(dim) {
            for ((s, &x), &m) in m2_b.iter_mut().zip(r).zip(&mean_b) {
                let d = x as f64 - m;
                *s += d * d;
            }
        }
        self.merge(nb as u64, &mean_b, &m2_b);
    }

    /// Merge a batch of `nb` rows with per-feature mean `mean_b` and squared deviations `m2_b`.
    pub fn merge(&mut self, nb: u64, mean_b: &[f64], m2_b: &[f64]) {
        if nb == 0 {
            return;
        }
        let (na, n) = (self.count as f64, (self.count + nb) as f64);
        let nbf = nb as f64;
        for j in 0..self.dim() {
            let delta = mean_b[j] - self.mean[j];
            self.mean[j] += delta * nbf / n;
            self.m2[j] += m2_b[j] + delta * delta * na * nbf / n;
        }
        self.count += nb;
    }
}

/// The observation normalizer: `clip((x - mean) / std, -c, c)` per feature of the joint
/// observation, with `shift` and `inv` cached from the statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsNorm {
    /// The statistics (each feature of the joint observation, `N * d`).
    pub stats: RunningStats,
    /// The clip `c`, in standard deviations.
    pub clip: f64,
    shift: Vec<f64>,
    inv: Vec<f64>,
}

impl ObsNorm {
    /// A normalizer over `stats`, clipping at `clip` standard deviations.
    pub fn new(stats: RunningStats, clip: f64) -> Self {
        let mut n = ObsNorm { stats, clip, shift: Vec::new(), inv: Vec::new() };
        n.refresh();
        n
    }

    fn refresh(&mut self) {
        let s = &self.stats;
        self.shift = s.mean.clone();
        self.inv = (0..s.dim()).map(|j| 1.0 / s.std(j)).collect();
    }

    /// Merge joint-observation rows (`dim` floats each) and refresh the cached factors.
    pub fn update(&mut self, joint: &[f32]) {
        self.stats.merge_rows(joint);
        self.refresh();
    }

    /// Normalize joint-observation rows in place.
    pub fn apply(&self, joint: &mut [f32]) {
        let dim = self.stats.dim();
        for r in joint.chunks_exact_mut(dim) {
            for ((x, &m), &k) in r.iter_mut().zip(&self.shift).zip(&self.inv) {
                *x = ((*x as f64 - m) * k).clamp(-self.clip, self.clip) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rows(seed: u64, n: usize, dim: usize) -> Vec<f32> {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        (0..n * dim).map(|k| r.random_range(-1.0f32..1.0) * (1 + k % dim) as f32 + (k % dim) as f32).collect()
    }

    /// Batches merged one by one give the mean and variance of all their rows at once, to
    /// rounding, and the same bits whenever the same batches come in the same order.
    #[test]
    fn merged_batches_match_the_statistics_of_all_rows() {
        let dim = 3;
        let all = rows(1, 1000, dim);
        let mut merged = RunningStats::new(dim);
        for b in all.chunks(dim * 137) {
            merged.merge_rows(b);
        }
        let mut once = RunningStats::new(dim);
        once.merge_rows(&all);
        assert_eq!(merged.count, 1000);
        for j in 0..dim {
            let col: Vec<f64> = all.iter().skip(j).step_by(dim).map(|&x| x as f64).collect();
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            let var = col.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / col.len() as f64;
            assert!((merged.mean[j] - mean).abs() < 1e-12 && (once.mean[j] - mean).abs() < 1e-12);
            assert!((merged.var(j) - var).abs() < 1e-10 * var, "{} vs {var}", merged.var(j));
        }
        let mut again = RunningStats::new(dim);
        for b in all.chunks(dim * 137) {
            again.merge_rows(b);
        }
        assert_eq!(again, merged);
    }

    #[test]
    fn before_any_row_the_normalizer_is_the_identity_and_it_clips() {
        let mut n = ObsNorm::new(RunningStats::new(2), 5.0);
        let mut x = [0.25f32, -3.0];
        n.apply(&mut x);
        assert!((x[0] - 0.25).abs() < 1e-7 && (x[1] + 3.0).abs() < 1e-6, "{x:?}");
        n.update(&[0.0, 1.0, 2.0, 1.0]); // feature 0: mean 1, std 1; feature 1 constant at 1
        let mut x = [3.0f32, 1.0, 100.0, 1.5];
        n.apply(&mut x);
        assert!((x[0] - 2.0).abs() < 1e-6 && x[1] == 0.0 && x[2] == 5.0 && x[3] == 5.0, "{x:?}");
    }
}
