//! Summary statistics of returns: mean and Student-t 95% confidence interval.

/// Two-sided 95% quantile of Student's t with `df` degrees of freedom (`t_{0.975, df}`).
/// Exact table (scipy.stats.t.ppf(0.975, df), 4 decimals) up to 30, then the Cornish-Fisher
/// expansion, which is within 1e-4 of the exact value from df = 30 on.
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281, 2.2010, 2.1788, 2.1604,
        2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860, 2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518,
        2.0484, 2.0452, 2.0423,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => TABLE[df - 1],
        _ => {
            let z = 1.959963984540054;
            let n = df as f64;
            let z3 = z * z * z;
            let z5 = z3 * z * z;
            z + (z3 + z) / (4.0 * n) + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * n * n)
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
    /// Half-width of the Student-t 95% interval of the mean; 0 for n < 2.
    pub ci95: f64,
}

/// Summarize `xs` (which must not be empty).
pub fn summarize(xs: &[f64]) -> Summary {
    let n = xs.len();
    assert!(n > 0, "summary of an empty sample");
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Summary { n, mean, std: 0.0, ci95: 0.0 };
    }
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    Summary { n, mean, std, ci95: t975(n - 1) * std / (n as f64).sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles() {
        assert_eq!(t975(4), 2.7764);
        // scipy.stats.t.ppf(0.975, 31) = 2.0395, (99) = 1.9842, (1000) = 1.9623
        assert!((t975(31) - 2.0395).abs() < 2e-4, "{}", t975(31));
        assert!((t975(99) - 1.9842).abs() < 1e-4, "{}", t975(99));
        assert!((t975(1000) - 1.9623).abs() < 1e-4);
    }

    #[test]
    fn summary_against_hand_numbers() {
        // numpy: x = [1, 2, 3, 4, 10]; mean 4.0, std(ddof=1) = 3.5355339059327378,
        // ci = 2.7764 * 3.5355 / sqrt(5) = 4.38995...
        let s = summarize(&[1.0, 2.0, 3.0, 4.0, 10.0]);
        assert_eq!(s.mean, 4.0);
        assert!((s.std - 3.5355339059327378).abs() < 1e-12);
        assert!((s.ci95 - 2.7764 * 3.5355339059327378 / 5f64.sqrt()).abs() < 1e-12);
        assert_eq!(summarize(&[3.0]).ci95, 0.0);
    }
}
