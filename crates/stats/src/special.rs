//! The special functions Student's t needs for non-integer degrees of freedom (Welch's df is
//! fractional): ln Γ and the regularized incomplete beta function.

use crate::error::{domain, Result};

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

/// Below this a Lentz denominator counts as zero and is replaced by it (Numerical Recipes' FPMIN).
const TINY: f64 = 1e-300;

/// One step of the modified Lentz recurrence with partial numerator `aa`: updates the running
/// `c` and `d` (each kept off zero) and returns the factor `c * d` the fraction is multiplied by.
fn lentz_step(aa: f64, c: &mut f64, d: &mut f64) -> f64 {
    *d = 1.0 + aa * *d;
    if d.abs() < TINY {
        *d = TINY;
    }
    *c = 1.0 + aa / *c;
    if c.abs() < TINY {
        *c = TINY;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// Continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes `betacf`):
/// each iteration takes the even and then the odd partial numerator.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const EPS: f64 = 1e-16;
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
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz_step(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), &mut c, &mut d);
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
pub(crate) fn inc_beta(a: f64, b: f64, x: f64, y: f64) -> f64 {
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * y.ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, y) / b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_of_integers_is_ln_factorial() {
        // Γ(n) = (n - 1)!: Γ(5) = 24, Γ(10) = 362880; Γ(1/2) = sqrt(π).
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn incomplete_beta_closed_forms() {
        // I_x(1, 1) = x; I_x(a, 1) = x^a; I_x(1, b) = 1 - (1 - x)^b.
        for x in [0.1, 0.5, 0.9] {
            assert!((regularized_incomplete_beta(1.0, 1.0, x).unwrap() - x).abs() < 1e-14);
            assert!((regularized_incomplete_beta(3.0, 1.0, x).unwrap() - x.powi(3)).abs() < 1e-14);
            assert!((regularized_incomplete_beta(1.0, 4.0, x).unwrap() - (1.0 - (1.0 - x).powi(4))).abs() < 1e-14);
        }
        assert!(regularized_incomplete_beta(0.0, 1.0, 0.5).is_err());
        assert!(regularized_incomplete_beta(1.0, 1.0, 1.5).is_err());
    }
}
