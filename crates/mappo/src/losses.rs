//! PPO's losses for one row and their gradients, written out by hand (the networks' backward
//! starts from these): the clipped surrogate of a diagonal Gaussian actor, its entropy, and
//! MAPPO's clipped value loss. Each returns the row's loss and `dL/d(input)`; the caller scales
//! by `1 / rows` for the mean.

/// `ln(2 pi) / 2`.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// Log-density of `a` under `N(mu, exp(log_std)^2)` per component, summed.
pub fn gaussian_logp(a: &[f32], mu: &[f32], log_std: &[f32]) -> f64 {
    a.iter()
        .zip(mu)
        .zip(log_std)
        .map(|((&a, &m), &ls)| {
            let z = (a as f64 - m as f64) / (ls as f64).exp();
            -0.5 * z * z - ls as f64 - HALF_LN_2PI
        })
        .sum()
}

/// Entropy of a diagonal Gaussian with `log_std`: `sum (log_std + ln(2 pi e) / 2)`; its
/// gradient with respect to each `log_std` is 1.
pub fn gaussian_entropy(log_std: &[f32]) -> f64 {
    log_std.iter().map(|&ls| ls as f64 + HALF_LN_2PI + 0.5).sum()
}

/// One row of the clipped surrogate `L = -min(r A, clip(r, 1 - eps, 1 + eps) A)` with
/// `r = exp(logp(a | mu, log_std) - logp_old)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surrogate {
    /// The row's loss.
    pub loss: f64,
    /// The probability ratio `r`.
    pub ratio: f64,
    /// True when the clipped branch is the minimum and its clip is active (no gradient).
    pub clipped: bool,
}

/// The surrogate of one row, and its gradient into `dmu` and `dlog_std` (both *added to*,
/// per action component, scaled by `scale`, e.g. `1 / rows`).
#[allow(clippy::too_many_arguments)] // each argument is one quantity of the row
pub fn surrogate(
    a: &[f32],
    mu: &[f32],
    log_std: &[f32],
    logp_old: f32,
    adv: f32,
    eps: f64,
    scale: f64,
    dmu: &mut [f32],
    dlog_std: &mut [f64],
) -> Surrogate {
    let logp = gaussian_logp(a, mu, log_std);
    let ratio = (logp - logp_old as f64).exp();
    let adv = adv as f64;
    let unclipped = ratio * adv;
    let clipped_val = ratio.clamp(1.0 - eps, 1.0 + eps) * adv;
    // min(): the unclipped branch carries the gradient when it is the smaller (or equal).
    let (loss, clipped) = if unclipped <= clipped_val { (-unclipped, false) } else { (-clipped_val, true) };
    if !clipped {
        // dL/dlogp = -A r; dlogp/dmu = (a - mu) / s^2; dlogp/dlog_std = z^2 - 1.
        let g = -adv * ratio * scale;
        for c in 0..a.len() {
            let s = (log_std[c] as f64).exp();
            let diff = a[c] as f64 - mu[c] as f64;
            dmu[c] += (g * diff / (s * s)) as f32;
            dlog_std[c] += g * (diff * diff / (s * s) - 1.0);
        }
    }
    Surrogate { loss, ratio, clipped }
}

/// MAPPO's clipped value loss of one output: `max((v - R)^2, (v_old + clip(v - v_old, -c, c) -
/// R)^2) / 2` (plain `(v - R)^2 / 2` with `c = 0`). Returns the loss and `dL/dv`.
pub fn value_loss(v: f32, v_old: f32, ret: f32, clip: f64) -> (f64, f64) {
    let (v, v_old, ret) = (v as f64, v_old as f64, ret as f64);
    let e = v - ret;
    if clip <= 0.0 {
        return (0.5 * e * e, e);
    }
    let dv = v - v_old;
    let vc = v_old + dv.clamp(-clip, clip);
    let ec = vc - ret;
    if e * e >= ec * ec {
        (0.5 * e * e, e)
    } else {
        // The clipped branch: its derivative passes only inside the clip.
        (0.5 * ec * ec, if dv.abs() < clip { ec } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central finite differences in f64 of a loss of (mu, log_std), against the analytic
    /// gradient, at points where the loss is smooth.
    #[test]
    fn surrogate_gradient_matches_finite_differences() {
        let a = [0.3f32, -0.7];
        let cases = [
            // (mu, log_std, logp_old offset, adv): ratio inside the clip; far above it with A > 0
            // (clipped, no gradient); exactly 1; below the clip with A < 0 (clipped).
            ([0.1f32, -0.5], [-0.4f32, -0.6], 0.05, 1.3f32),
            ([0.25f32, -0.65], [-0.9f32, -0.9], -0.8, 0.7),
            ([1.5f32, 0.8], [-0.5f32, -0.5], 0.0, 2.0),
            ([0.0f32, 0.0], [-0.2f32, 0.1], 0.3, -1.1),
        ];
        for (mu, ls, off, adv) in cases {
            let logp_old = (gaussian_logp(&a, &mu, &ls) + off) as f32;
            let (mut dmu, mut dls) = ([0f32; 2], [0f64; 2]);
            let s = surrogate(&a, &mu, &ls, logp_old, adv, 0.2, 1.0, &mut dmu, &mut dls);
            let f = |mu: [f32; 2], ls: [f32; 2]| {
                surrogate(&a, &mu, &ls, logp_old, adv, 0.2, 1.0, &mut [0.0; 2], &mut [0.0; 2]).loss
            };
            let h = 1e-3f32;
            for c in 0..2 {
                let (mut up, mut dn) = (mu, mu);
                up[c] += h;
                dn[c] -= h;
                let fd = (f(up, ls) - f(dn, ls)) / (up[c] as f64 - dn[c] as f64);
                assert!((fd - dmu[c] as f64).abs() < 2e-3 * (1.0 + fd.abs()), "dmu[{c}] {} vs fd {fd} ({s:?})", dmu[c]);
                let (mut up, mut dn) = (ls, ls);
                up[c] += h;
                dn[c] -= h;
                let fd = (f(mu, up) - f(mu, dn)) / (up[c] as f64 - dn[c] as f64);
                assert!((fd - dls[c]).abs() < 2e-3 * (1.0 + fd.abs()), "dlog_std[{c}] {} vs fd {fd} ({s:?})", dls[c]);
            }
        }
        // The second case is clipped (ratio e^0.8 > 1.2 with A > 0): no gradient at all.
        let logp_old = (gaussian_logp(&a, &[0.25, -0.65], &[-0.9, -0.9]) - 0.8) as f32;
        let (mut dmu, mut dls) = ([0f32; 2], [0f64; 2]);
        let s = surrogate(&a, &[0.25, -0.65], &[-0.9, -0.9], logp_old, 0.7, 0.2, 1.0, &mut dmu, &mut dls);
        assert!(s.clipped && dmu == [0.0; 2] && dls == [0.0; 2], "{s:?}");
    }

    #[test]
    fn value_loss_gradient_matches_finite_differences() {
        // (v, v_old, R, clip): inside the clip (both branches agree); outside it with the
        // unclipped error larger; outside it with the clipped error larger; clipping off.
        for (v, v_old, ret, clip) in
            [(1.0f32, 0.9, -0.5, 0.2), (3.0f32, 0.0, 0.0, 0.5), (3.0f32, 0.0, 2.0, 0.5), (2.0f32, 1.0, 0.0, 0.0)]
        {
            let (_, g) = value_loss(v, v_old, ret, clip);
            let h = 1e-3f32;
            let fd = (value_loss(v + h, v_old, ret, clip).0 - value_loss(v - h, v_old, ret, clip).0)
                / ((v + h) as f64 - (v - h) as f64);
            assert!((fd - g).abs() < 1e-3, "v {v} v_old {v_old} R {ret} clip {clip}: {g} vs fd {fd}");
        }
        // Outside the clip, the clipped branch the max picks has no gradient.
        assert_eq!(value_loss(0.0, 3.0, -3.0, 0.5), (0.5 * 5.5 * 5.5, 0.0));
        assert_eq!(value_loss(3.0, 0.0, 0.0, 0.5), (4.5, 3.0));
    }

    #[test]
    fn entropy_and_logp_of_a_standard_normal() {
        assert!((gaussian_entropy(&[0.0]) - 1.418_938_533).abs() < 1e-8);
        assert!((gaussian_logp(&[0.0], &[0.0], &[0.0]) + HALF_LN_2PI).abs() < 1e-12);
    }
}
