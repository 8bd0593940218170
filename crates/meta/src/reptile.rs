//! Reptile's meta step (Nichol et al. 2018; paper eq. 11) over flat parameter vectors, and its
//! step-size schedule.

use serde::{Deserialize, Serialize};

/// How the task differences are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// `theta <- theta + eps * sum_i (phi_i - theta)`: the paper's eq. 11.
    #[default]
    Sum,
    /// `theta <- theta + eps * mean_i (phi_i - theta)`: the Reptile reference code.
    Mean,
}

/// The meta step size `eps`, linear from `start` at epoch 0 to `end` at the last epoch
/// (Reptile anneals it linearly to 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct EpsSchedule {
    /// Step size at the first epoch.
    pub start: f64,
    /// Step size at the last epoch.
    pub end: f64,
}

impl EpsSchedule {
    /// Step size at `epoch` of `epochs` (0-based; constant when there is a single epoch).
    pub fn at(&self, epoch: u64, epochs: u64) -> f64 {
        if epochs <= 1 {
            return self.start;
        }
        let frac = epoch.min(epochs - 1) as f64 / (epochs - 1) as f64;
        self.start + (self.end - self.start) * frac
    }
}

/// `theta <- theta + eps * combine_i (phi_i - theta)`, summing the differences in slot order
/// (so the result does not depend on which inner loop finished first).
pub fn meta_step(theta: &mut [f32], phis: &[&[f32]], eps: f64, form: Form) {
    assert!(!phis.is_empty(), "meta step without inner loops");
    let scale = match form {
        Form::Sum => eps,
        Form::Mean => eps / phis.len() as f64,
    } as f32;
    for (k, t) in theta.iter_mut().enumerate() {
        let mut delta = 0.0f32;
        for phi in phis {
            delta += phi[k] - *t;
        }
        *t += scale * delta;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum_and_mean_forms_on_hand_made_vectors() {
        let phi1 = [1.0f32, 2.0, -1.0];
        let phi2 = [3.0f32, 0.0, -1.0];
        let mut t = [0.0f32, 1.0, 1.0];
        meta_step(&mut t, &[&phi1, &phi2], 0.5, Form::Sum);
        // deltas: (1 + 3), (1 - 1), (-2 - 2) => theta + 0.5 * (4, 0, -4)
        assert_eq!(t, [2.0, 1.0, -1.0]);
        let mut t = [0.0f32, 1.0, 1.0];
        meta_step(&mut t, &[&phi1, &phi2], 0.5, Form::Mean);
        assert_eq!(t, [1.0, 1.0, 0.0]);
        // eps = 1 with the mean form lands on the average of the phis.
        let mut t = [0.0f32, 1.0, 1.0];
        meta_step(&mut t, &[&phi1, &phi2], 1.0, Form::Mean);
        assert_eq!(t, [2.0, 1.0, -1.0]);
    }

    #[test]
    fn eps_is_annealed_linearly() {
        let s = EpsSchedule { start: 1.0, end: 0.0 };
        assert_eq!(s.at(0, 11), 1.0);
        assert!((s.at(5, 11) - 0.5).abs() < 1e-12);
        assert_eq!(s.at(10, 11), 0.0);
        assert_eq!(s.at(99, 11), 0.0);
        assert_eq!(s.at(0, 1), 1.0);
    }

    /// Toy problem: each task's inner loop moves phi towards its own optimum; Reptile's theta
    /// must end up near the point that is equally close to all optima (here their mean).
    #[test]
    fn theta_moves_towards_the_task_solutions() {
        let optima = [[2.0f32, 0.0], [-2.0, 0.0], [0.0, 4.0]];
        let mut theta = [10.0f32, -10.0];
        let sched = EpsSchedule { start: 0.3, end: 0.05 };
        for epoch in 0..400 {
            let phis: Vec<[f32; 2]> = optima
                .iter()
                .map(|o| {
                    let mut phi = theta;
                    for _ in 0..5 {
                        // gradient step on |phi - o|^2 / 2 with lr 0.2
                        for d in 0..2 {
                            phi[d] -= 0.2 * (phi[d] - o[d]);
                        }
                    }
                    phi
                })
                .collect();
            let refs: Vec<&[f32]> = phis.iter().map(|p| p.as_slice()).collect();
            meta_step(&mut theta, &refs, sched.at(epoch, 400), Form::Sum);
        }
        let mean = [0.0f32, 4.0 / 3.0];
        assert!((theta[0] - mean[0]).abs() < 1e-3 && (theta[1] - mean[1]).abs() < 1e-3, "{theta:?}");
    }
}
