//! `MaddpgConfig`: the learner's hyper-parameters as data. `init` (beside the learner, in
//! `maddpg.rs`) builds the learner.
//!
//! Defaults follow openai/maddpg (`experiments/train.py`, `maddpg/trainer/maddpg.py`) unless noted.

use serde::{Deserialize, Serialize};

use crate::error::{check, Result};
use crate::noise::NoiseConfig;
use crate::prior::ActorPrior;

/// Hyper-parameters of MADDPG (paper section 3.3.1, eq. 8-10). A TOML `[maddpg]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct MaddpgConfig {
    /// Units in each of the two hidden layers of every actor and critic. Default 64
    /// (paper section 4.3; openai/maddpg `--num-units 64`).
    pub hidden: usize,
    /// Adam learning rate of the actors (dimensionless step size). Default 1e-2 (openai/maddpg `--lr`).
    #[serde(alias = "actor_lr")]
    pub actor_lr: f64,
    /// Adam learning rate of the critics. Default 1e-2 (openai/maddpg `--lr`).
    #[serde(alias = "critic_lr")]
    pub critic_lr: f64,
    /// Discount factor per env step, in [0, 1). Default 0.95 (openai/maddpg `--gamma`).
    pub gamma: f64,
    /// Soft target update rate of eq. 10, `t <- (1 - tau) t + tau s`, in (0, 1]. Default 0.01
    /// (openai/maddpg `polyak = 1 - 1e-2`).
    pub tau: f64,
    /// Transitions per gradient update (sampled uniformly with replacement). Default 256
    /// (openai/maddpg uses 1024; 256 learns within the seeds' noise of the
    /// other schedules measured, docs/implementation-details.md, "Update schedule").
    #[serde(alias = "batch_size")]
    pub batch_size: usize,
    /// Gradient clipping: each parameter tensor of each agent is rescaled to at most this L2
    /// norm (`tf.clip_by_norm` per variable, as openai/maddpg's `minimize_and_clip`). 0 disables.
    /// Default 0.5 (openai/maddpg `grad_norm_clipping=0.5`).
    #[serde(alias = "max_grad_norm")]
    pub max_grad_norm: f64,
    /// Weight of the action regulariser `mean(pre_tanh^2)` in the actor loss. Default 1e-3
    /// (openai/maddpg `p_reg * 1e-3`).
    #[serde(alias = "action_reg")]
    pub action_reg: f64,
    /// Adam first-moment decay. Default 0.9 (PyTorch/TensorFlow default).
    #[serde(alias = "adam_beta1")]
    pub adam_beta1: f64,
    /// Adam second-moment decay. Default 0.999 (PyTorch/TensorFlow default).
    #[serde(alias = "adam_beta2")]
    pub adam_beta2: f64,
    /// Adam epsilon, added to `sqrt(v_hat)` (PyTorch form). Default 1e-8.
    #[serde(alias = "adam_eps")]
    pub adam_eps: f64,
    /// Replay buffer capacity in joint transitions (ring buffer, grows lazily). Default 1_000_000
    /// (openai/maddpg `ReplayBuffer(1e6)`).
    #[serde(alias = "replay_capacity")]
    pub replay_capacity: usize,
    /// Exploration noise on the actions while collecting experience.
    pub noise: NoiseConfig,
    /// Two critics per agent, the TD target taking the smaller of the two target critics
    /// (clipped double Q: TD3, Fujimoto et al. 2018; MATD3, Ackermann et al. 2019). The actor
    /// follows the first. Default false (MADDPG: one critic).
    pub twin_critics: bool,
    /// Standard deviation of the Gaussian added to the target actors' actions in the TD target
    /// (TD3's target policy smoothing), in action units; 0 disables. Default 0 (MADDPG; TD3: 0.2).
    pub target_noise: f64,
    /// The target-action noise is clipped to `[-c, c]` before it is added (the sum is then
    /// clipped to the action box). Default 0.5 (TD3).
    pub target_noise_clip: f64,
    /// Critic updates per actor update; the actors and all target networks move only on every
    /// `policy-delay`-th update (TD3's delayed policy update). Default 1 (MADDPG; TD3: 2).
    pub policy_delay: u64,
    /// A fixed term added to every actor's pre-activation output: `"none"` (MADDPG's actor, the
    /// default) or `"pd"` (a residual on a PD law towards the agent's own landmark, with the
    /// scripted controller's gains; see [`ActorPrior`]).
    pub actor_prior: ActorPrior,
    /// How the actors' output layer starts: `"uniform"` (PyTorch's `nn.Linear` default, like
    /// every other layer; the default) or `"zero"` (weights and biases 0, so every actor starts
    /// as exactly `tanh(prior)`: with `actor-prior = "scripted"` the scripted controller).
    /// Only the initial weights change; the draws are the same, so every other tensor is the
    /// `uniform` init float for float.
    pub actor_output_init: ActorOutputInit,
}

/// The actors' output-layer initialisation (`maddpg.actor-output-init`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorOutputInit {
    /// `U(-1/sqrt(H), 1/sqrt(H))`, as every other layer (MADDPG's; the default).
    #[default]
    Uniform,
    /// All zero: the actor's output is its prior's alone until the first update.
    Zero,
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        Self {
            hidden: 64,
            actor_lr: 1e-2,
            critic_lr: 1e-2,
            gamma: 0.95,
            tau: 0.01,
            batch_size: 256,
            max_grad_norm: 0.5,
            action_reg: 1e-3,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            replay_capacity: 1_000_000,
            noise: NoiseConfig::default(),
            twin_critics: false,
            target_noise: 0.0,
            target_noise_clip: 0.5,
            policy_delay: 1,
            actor_prior: ActorPrior::None,
            actor_output_init: ActorOutputInit::Uniform,
        }
    }
}

impl MaddpgConfig {
    /// Reject impossible values with an error naming the field, the value and the allowed range.
    pub fn validate(&self) -> Result<()> {
        check((1..=65_536).contains(&self.hidden), "maddpg.hidden", self.hidden, "must be in [1, 65536]")?;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        check(pos(self.actor_lr), "maddpg.actor-lr", self.actor_lr, "must be finite and > 0")?;
        check(pos(self.critic_lr), "maddpg.critic-lr", self.critic_lr, "must be finite and > 0")?;
        check((0.0..1.0).contains(&self.gamma), "maddpg.gamma", self.gamma, "must be in [0, 1)")?;
        check(self.tau > 0.0 && self.tau <= 1.0, "maddpg.tau", self.tau, "must be in (0, 1]")?;
        check(self.batch_size >= 1, "maddpg.batch-size", self.batch_size, "must be >= 1")?;
        check(
            self.max_grad_norm.is_finite() && self.max_grad_norm >= 0.0,
            "maddpg.max-grad-norm",
            self.max_grad_norm,
            "must be finite and >= 0 (0 disables clipping)",
        )?;
        check(
            self.action_reg.is_finite() && self.action_reg >= 0.0,
            "maddpg.action-reg",
            self.action_reg,
            "must be finite and >= 0",
        )?;
        check((0.0..1.0).contains(&self.adam_beta1), "maddpg.adam-beta1", self.adam_beta1, "must be in [0, 1)")?;
        check((0.0..1.0).contains(&self.adam_beta2), "maddpg.adam-beta2", self.adam_beta2, "must be in [0, 1)")?;
        check(pos(self.adam_eps), "maddpg.adam-eps", self.adam_eps, "must be finite and > 0")?;
        check(self.replay_capacity >= 1, "maddpg.replay-capacity", self.replay_capacity, "must be >= 1")?;
        check(
            self.target_noise.is_finite() && self.target_noise >= 0.0,
            "maddpg.target-noise",
            self.target_noise,
            "must be finite and >= 0 (0 disables target smoothing)",
        )?;
        check(
            self.target_noise_clip.is_finite() && self.target_noise_clip >= 0.0,
            "maddpg.target-noise-clip",
            self.target_noise_clip,
            "must be finite and >= 0",
        )?;
        check(self.policy_delay >= 1, "maddpg.policy-delay", self.policy_delay, "must be >= 1")?;
        self.noise.validate()
    }

    /// Critics per agent: 2 with `twin-critics`, else 1.
    pub fn critics_per_agent(&self) -> usize {
        if self.twin_critics {
            2
        } else {
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        MaddpgConfig::default().validate().unwrap();
    }

    #[test]
    fn gamma_error_names_field_value_and_range() {
        let cfg = MaddpgConfig { gamma: 1.5, ..Default::default() };
        let msg = cfg.validate().unwrap_err().to_string();
        assert_eq!(msg, "maddpg.gamma = 1.5: must be in [0, 1)");
    }

    #[test]
    fn each_bad_field_is_named() {
        let cases: Vec<(MaddpgConfig, &str)> = vec![
            (MaddpgConfig { hidden: 0, ..Default::default() }, "maddpg.hidden = 0"),
            (MaddpgConfig { tau: 0.0, ..Default::default() }, "maddpg.tau = 0"),
            (MaddpgConfig { actor_lr: f64::NAN, ..Default::default() }, "maddpg.actor-lr = NaN"),
            (MaddpgConfig { batch_size: 0, ..Default::default() }, "maddpg.batch-size = 0"),
            (MaddpgConfig { max_grad_norm: -1.0, ..Default::default() }, "maddpg.max-grad-norm = -1"),
            (MaddpgConfig { target_noise: -0.2, ..Default::default() }, "maddpg.target-noise = -0.2"),
            (MaddpgConfig { target_noise_clip: f64::INFINITY, ..Default::default() }, "maddpg.target-noise-clip = inf"),
            (MaddpgConfig { policy_delay: 0, ..Default::default() }, "maddpg.policy-delay = 0"),
            (
                MaddpgConfig { noise: NoiseConfig { std_start: -0.1, ..Default::default() }, ..Default::default() },
                "maddpg.noise.std-start = -0.1",
            ),
        ];
        for (cfg, prefix) in cases {
            let msg = cfg.validate().unwrap_err().to_string();
            assert!(msg.starts_with(prefix), "{msg:?} should start with {prefix:?}");
        }
    }

    #[test]
    fn toml_round_trip_and_unknown_fields_rejected() {
        let cfg: MaddpgConfig = toml::from_str("gamma = 0.9\n[noise]\nstd-start = 0.3\n").unwrap();
        assert_eq!(cfg.gamma, 0.9);
        assert_eq!(cfg.noise.std_start, 0.3);
        assert_eq!(cfg.hidden, 64);
        let text = toml::to_string(&cfg).unwrap();
        let back: MaddpgConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, cfg);
        // Run directories written before the keys became kebab-case stay loadable.
        let old: MaddpgConfig = toml::from_str("batch_size = 64\n[noise]\nstd_start = 0.2\n").unwrap();
        assert_eq!((old.batch_size, old.noise.std_start), (64, 0.2));
        let err = toml::from_str::<MaddpgConfig>("gama = 0.9\n").unwrap_err();
        assert!(err.to_string().contains("gama"), "{err}");
    }
}
