//! `ActorPrior`: an optional fixed (not learned) term added to every actor's pre-activation
//! output, `mu_i(o_i) = tanh(MLP_i(o_i) + prior_i(o_i))`.
//!
//! Why: a plain MADDPG actor comes to rest 3-6 cm short of its landmark, because its critic does
//! not resolve the +0.009 of return that the last few centimetres are worth
//! (docs/experiments/what-limits-meta-at-beta-1.md, "What the gap is made of"). With the `pd`
//! prior the actor's output is a residual on a PD law towards the agent's
//! own landmark, `KP * r_i - KD * v_i` (the scripted controller's gains): resting off the landmark
//! then needs the MLP to cancel a non-zero term, and the place the actor rests without any push is
//! the landmark itself. Measured (10 seeds, beta 1): the learned MLP does cancel it, and the agents
//! still rest 3-5 cm short; what the prior buys is a better policy at the paper's budget, not
//! precision (docs/experiments/can-a-pd-or-scripted-prior-help-finetuning.md).
//! Residual policies on a hand-written controller: Silver et al. 2018 ("Residual Policy Learning"),
//! Johannink et al. 2019 ("Residual Reinforcement Learning for Robot Control"). The prior has no
//! parameters, so the parameter layout, Adam, Reptile and the checkpoints' tensors are unchanged;
//! the checkpoint header records it.

use chrono_env::scenario::{own_landmark_obs, VELOCITY_OBS};
use chrono_env::scripted::{context_wait_distance, unclipped_action, ScriptedGains, DEFAULT_KD, DEFAULT_KP};
use chrono_env::ACT_DIM;
use serde::{Deserialize, Serialize};

/// Gain of the `pd` prior on the distance to the own landmark, action per metre: the scripted
/// controller's `kp` (tuned on training task 0, chrono_env::scripted::ScriptedGains).
pub const PRIOR_KP: f32 = DEFAULT_KP as f32;
/// Gain of the `pd` prior on the own velocity, action per m/s: the scripted controller's `kd`.
pub const PRIOR_KD: f32 = DEFAULT_KD as f32;

/// The fixed term of the actors' output (`maddpg.actor-prior`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorPrior {
    /// No prior: `tanh(MLP(o))`, MADDPG's actor (the paper's). The default.
    #[default]
    None,
    /// `tanh(MLP_i(o_i) + PRIOR_KP * r_i - PRIOR_KD * v_i)`, `r_i` agent `i`'s own landmark
    /// relative to it and `v_i` its velocity, both read from its observation.
    Pd,
    /// `tanh(MLP_i(o_i) + s_i(o_i))`, `s_i` the order-free scripted controller's action before
    /// clipping (chrono_env::scripted::unclipped_action with the default gains): the PD law,
    /// the repulsion from close neighbours, and holding back at the wait distance of the
    /// observation's order context. It needs that context (`env.context = "inferred"` or
    /// `"oracle"`), and holds back whatever beta is. With a zero output layer
    /// (`maddpg.actor-output-init = "zero"`) the actor starts as that controller, up to tanh
    /// instead of clipping.
    Scripted,
    /// `tanh(MLP_i(o_i) + atanh(clip(s_i(o_i), -EXACT_LIMIT, EXACT_LIMIT)))`: the same law, put
    /// through the inverse of the actor's tanh after the scripted controller's own clipping, so
    /// that with a zero output layer the actor's action is the controller's (to within 1e-3),
    /// where `scripted` gives `tanh(s_i)`, softer than clipping between |s| = 0.2 and 3 (measured at
    /// epoch 0, beta 3, training orders: 0.7 of team return at N = 3, 0.9 at N = 4).
    ScriptedExact,
}

/// Largest |action| the `scripted-exact` prior asks of the tanh: `atanh(1)` is infinite, and
/// `atanh(1 - 1e-3) = 3.8` keeps the pre-activation small enough for the MLP to move it.
pub const EXACT_LIMIT: f64 = 1.0 - 1e-3;

impl ActorPrior {
    /// The TOML / checkpoint-header spelling.
    pub fn name(self) -> &'static str {
        match self {
            ActorPrior::None => "none",
            ActorPrior::Pd => "pd",
            ActorPrior::Scripted => "scripted",
            ActorPrior::ScriptedExact => "scripted-exact",
        }
    }

    /// Parse the spelling of [`ActorPrior::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "none" => Some(ActorPrior::None),
            "pd" => Some(ActorPrior::Pd),
            "scripted" => Some(ActorPrior::Scripted),
            "scripted-exact" => Some(ActorPrior::ScriptedExact),
            _ => None,
        }
    }

    /// Whether an `n_agents`-agent learner with `obs_dim` floats per observation can use this
    /// prior: `pd` reads the env's layout ([`chrono_env::obs_dim`] floats at least), `scripted`
    /// also the context's wait distance after it (one float more; that it is a context and not
    /// another feature is checked where the env's config is known).
    pub fn fits(self, n_agents: usize, obs_dim: usize) -> bool {
        match self {
            ActorPrior::None => true,
            ActorPrior::Pd => obs_dim >= chrono_env::obs_dim(n_agents),
            ActorPrior::Scripted | ActorPrior::ScriptedExact => obs_dim > chrono_env::obs_dim(n_agents),
        }
    }

    /// The smallest observation [`ActorPrior::fits`] accepts, for error messages.
    pub fn min_obs_dim(self, n_agents: usize) -> usize {
        match self {
            ActorPrior::None => 1,
            ActorPrior::Pd => chrono_env::obs_dim(n_agents),
            ActorPrior::Scripted | ActorPrior::ScriptedExact => chrono_env::obs_dim(n_agents) + 1,
        }
    }

    /// Add agent `i`'s prior, computed from its observation `obs` (one agent's `D` floats) in an
    /// `n`-agent team, to its `ACT_DIM` pre-activation floats `pre`.
    #[inline]
    pub fn add(self, n: usize, i: usize, obs: &[f32], pre: &mut [f32]) {
        match self {
            ActorPrior::None => {}
            ActorPrior::Pd => {
                let g = own_landmark_obs(i);
                for (c, p) in pre.iter_mut().enumerate().take(ACT_DIM) {
                    *p += PRIOR_KP * obs[g + c] - PRIOR_KD * obs[VELOCITY_OBS + c];
                }
            }
            ActorPrior::Scripted | ActorPrior::ScriptedExact => {
                let hold = context_wait_distance(obs, n);
                let a = unclipped_action(obs, n, i, hold, &ScriptedGains::default());
                let term = |x: f64| match self {
                    ActorPrior::ScriptedExact => x.clamp(-EXACT_LIMIT, EXACT_LIMIT).atanh() as f32,
                    _ => x as f32,
                };
                pre[0] += term(a.x);
                pre[1] += term(a.y);
            }
        }
    }

    /// [`ActorPrior::add`] over a stacked `[N, m, ACT_DIM]` pre-activation block whose
    /// observations are rows `k0..k0 + m` of the `[N, b, D]` agent-major `obs`.
    pub(crate) fn add_stacked(self, obs: &[f32], d: usize, b: usize, k0: usize, m: usize, pre: &mut [f32]) {
        if self == ActorPrior::None {
            return;
        }
        let n = pre.len() / (m * ACT_DIM);
        for i in 0..n {
            for r in 0..m {
                let row = (i * b + k0 + r) * d;
                let out = (i * m + r) * ACT_DIM;
                self.add(n, i, &obs[row..row + d], &mut pre[out..out + ACT_DIM]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use chrono_env::scenario::observe;
    use chrono_env::{WorldParams, WorldState};

    #[test]
    fn pd_reads_the_own_landmark_and_velocity_of_the_env_observation() {
        // A 3-agent state with known positions: agent 1 at (0.5, -0.2) moving (0.3, 0.1), its
        // landmark at (0.1, 0.4): the prior must be 8 * (-0.4, 0.6) - (0.3, 0.1).
        let p = WorldParams::default();
        let mut s = WorldState::zeros(3);
        s.px[..3].copy_from_slice(&[0.0, 0.5, -0.6]);
        s.py[..3].copy_from_slice(&[0.0, -0.2, 0.7]);
        s.vx[1] = 0.3;
        s.vy[1] = 0.1;
        s.lx[..3].copy_from_slice(&[0.9, 0.1, -0.9]);
        s.ly[..3].copy_from_slice(&[0.9, 0.4, -0.9]);
        let d = chrono_env::obs_dim(3);
        let mut obs = vec![0.0f32; 3 * d];
        observe(&p, &s, &mut obs);
        let mut pre = [0.25f32, -0.5];
        ActorPrior::Pd.add(3, 1, &obs[d..2 * d], &mut pre);
        let want = [0.25 + 8.0 * -0.4 - 0.3, -0.5 + 8.0 * 0.6 - 0.1];
        for (g, w) in pre.iter().zip(want) {
            assert!((g - w).abs() < 1e-5, "{pre:?} vs {want:?}");
        }
        let mut none = [0.25f32, -0.5];
        ActorPrior::None.add(3, 1, &obs[d..2 * d], &mut none);
        assert_eq!(none, [0.25, -0.5]);
    }

    #[test]
    fn stacked_matches_per_agent() {
        // N = 2 agents, b = 3 rows, D = obs_dim(2) = 12; rows 1..3 of each agent.
        let (n, b, d) = (2, 3, chrono_env::obs_dim(2));
        let obs: Vec<f32> = (0..n * b * d).map(|k| (k as f32 * 0.37).sin()).collect();
        let (k0, m) = (1, 2);
        let mut pre = vec![0.1f32; n * m * ACT_DIM];
        ActorPrior::Pd.add_stacked(&obs, d, b, k0, m, &mut pre);
        for i in 0..n {
            for r in 0..m {
                let mut one = [0.1f32; ACT_DIM];
                let row = (i * b + k0 + r) * d;
                ActorPrior::Pd.add(n, i, &obs[row..row + d], &mut one);
                assert_eq!(&pre[(i * m + r) * ACT_DIM..(i * m + r + 1) * ACT_DIM], &one);
            }
        }
    }

    #[test]
    fn scripted_is_the_scripted_controllers_unclipped_law_with_the_context_wait() {
        let p = WorldParams::default();
        let mut s = WorldState::zeros(3);
        s.px[..3].copy_from_slice(&[0.0, 0.2, -0.6]);
        s.py[..3].copy_from_slice(&[0.0, 0.1, 0.7]);
        s.vx[0] = -0.2;
        s.lx[..3].copy_from_slice(&[0.9, 0.1, -0.9]);
        s.ly[..3].copy_from_slice(&[0.4, 0.4, -0.9]);
        let d = chrono_env::obs_dim(3) + 2;
        let mut obs = vec![0.0f32; 3 * d];
        observe(&p, &s, &mut obs);
        obs[chrono_env::obs_dim(3)] = 0.3; // agent 0's wait distance
        let mut pre = [0.5f32, -0.25];
        ActorPrior::Scripted.add(3, 0, &obs[..d], &mut pre);
        let a = unclipped_action(&obs[..d], 3, 0, 0.3, &ScriptedGains::default());
        assert!(a.x.abs() > 1.0, "unclipped: {a:?}");
        assert!((pre[0] - (0.5 + a.x as f32)).abs() < 1e-6 && (pre[1] - (-0.25 + a.y as f32)).abs() < 1e-6);
        // Holding back changes it, and a neighbour 0.22 m away pushes agent 0 away from it.
        let free = unclipped_action(&obs[..d], 3, 0, 0.0, &ScriptedGains::default());
        assert!((free - a).norm() > 1.0, "{free:?} vs {a:?}");
        assert!(ActorPrior::Scripted.fits(3, d) && !ActorPrior::Scripted.fits(3, d - 2));
        assert_eq!(ActorPrior::Scripted.min_obs_dim(3), chrono_env::obs_dim(3) + 1);
        // scripted-exact: tanh of its term is the clipped law.
        let mut exact = [0.0f32; 2];
        ActorPrior::ScriptedExact.add(3, 0, &obs[..d], &mut exact);
        let want = [a.x.clamp(-1.0, 1.0), a.y.clamp(-1.0, 1.0)];
        for c in 0..2 {
            assert!((exact[c].tanh() as f64 - want[c]).abs() <= 1.01e-3, "{exact:?} vs {want:?}");
        }
        assert!(ActorPrior::ScriptedExact.fits(3, d) && !ActorPrior::ScriptedExact.fits(3, d - 2));
    }

    #[test]
    fn names_round_trip() {
        for p in [ActorPrior::None, ActorPrior::Pd, ActorPrior::Scripted, ActorPrior::ScriptedExact] {
            assert_eq!(ActorPrior::from_name(p.name()), Some(p));
        }
        assert_eq!(ActorPrior::from_name("PD"), None);
    }
}
