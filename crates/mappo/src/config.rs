//! `MappoConfig`: the learner's hyper-parameters as data; `init` builds the learner.
//!
//! Defaults follow MAPPO's MPE settings (Yu et al. 2021, "The Surprising Effectiveness of PPO in
//! Cooperative Multi-Agent Games", appendix tables; their `on-policy` code) where they fit
//! chrono's batched world, and cleanrl's `ppo_continuous_action.py` for the Gaussian actor;
//! each field says which.

use chrono_env::ACT_DIM;
use serde::{Deserialize, Serialize};

use crate::error::{check, Result};

/// What each agent's advantage is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardMode {
    /// Each agent its own reward (the paper's eq. 5 per agent); the value has one head per agent.
    #[default]
    Own,
    /// Every agent the team's reward (the sum over agents), as MAPPO's shared-reward MPE tasks.
    Team,
}

/// How the value's targets are scaled ([`MappoConfig::value_norm`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ValueNorm {
    /// The value predicts returns as they are (chrono's returns span about 50 per agent).
    #[default]
    Off,
    /// Running mean-std of each head's returns (MAPPO's `ValueNorm` with all-history
    /// statistics): the value predicts `(R - mean) / std`; GAE de-normalizes its outputs.
    Running,
    /// As `running`, and every time the statistics move, the value's output layer is rescaled
    /// so that its de-normalized outputs stay what they were (PopArt's "preserving outputs
    /// precisely", van Hasselt et al. 2016).
    Popart,
}

impl ValueNorm {
    /// The name as written in TOML.
    pub fn name(self) -> &'static str {
        match self {
            ValueNorm::Off => "off",
            ValueNorm::Running => "running",
            ValueNorm::Popart => "popart",
        }
    }
    fn is_off(&self) -> bool {
        *self == ValueNorm::Off
    }
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_default_obs_clip(c: &f64) -> bool {
    c.to_bits() == DEFAULT_OBS_CLIP.to_bits()
}

/// [`MappoConfig::obs_clip`]'s default: 10 standard deviations (Stable-Baselines3's
/// `VecNormalize` `clip_obs`).
pub const DEFAULT_OBS_CLIP: f64 = 10.0;

/// Hyper-parameters of MAPPO. A TOML `[mappo]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct MappoConfig {
    /// Units in each of the two hidden layers of the actor and of the value. Default 64
    /// (MAPPO's MPE `hidden_size`; chrono's MADDPG networks).
    pub hidden: usize,
    /// Worlds stepped at once while collecting a rollout. Default 1024.
    pub envs: usize,
    /// Batched steps per rollout (each steps every world once); a multiple of the episode
    /// length, so that every rollout is whole episodes. Default 25 (one episode).
    pub rollout_steps: usize,
    /// Passes over each rollout. Default 4.
    pub epochs: usize,
    /// Minibatches per pass (of world-steps; each carries all agents). Default 4.
    pub minibatches: usize,
    /// Adam learning rate of the actor. Default 1e-3.
    pub actor_lr: f64,
    /// Adam learning rate of the value. Default 1e-3.
    pub value_lr: f64,
    /// Anneal both learning rates linearly to 0 over the run ([`MappoConfig::lr_scale`]).
    /// Default true (cleanrl `anneal_lr`).
    pub anneal_lr: bool,
    /// Discount per env step, in [0, 1). Default 0.99 (MAPPO).
    pub gamma: f64,
    /// GAE's lambda, in [0, 1]. Default 0.95 (MAPPO).
    pub gae_lambda: f64,
    /// PPO's ratio clip epsilon, in (0, 1). Default 0.2 (MAPPO).
    pub clip: f64,
    /// The value's clip around the rollout's old value, in return units; 0 disables (plain
    /// squared error). Default 10 (MAPPO clips by 0.2 on *normalized* values; chrono's returns
    /// are not normalized and span ~50, so the clip is scaled to keep the same role).
    pub value_clip: f64,
    /// Weight of the Gaussian's entropy bonus in the actor loss. Default 0 (cleanrl's
    /// continuous PPO; MAPPO uses 0.01 on discrete MPE actions).
    pub entropy_coef: f64,
    /// Global L2 norm the actor's and the value's gradients are each clipped to (PyTorch's
    /// `clip_grad_norm_`); 0 disables. Default 0.5 (cleanrl).
    pub max_grad_norm: f64,
    /// Normalize advantages per minibatch to mean 0, std 1. Default true (MAPPO, cleanrl).
    pub normalize_advantages: bool,
    /// Initial log standard deviation of the actions (a state-independent parameter per action
    /// component). Default -0.5 (std 0.61 for forces clipped to [-1, 1]).
    pub log_std_init: f64,
    /// Factor on the initial weights of the actor's output layer (small, so the first actions
    /// are near 0 and the std dominates: cleanrl's `std=0.01` output layer). Default 0.01.
    pub actor_output_scale: f64,
    /// Own or team rewards. Default own.
    pub reward: RewardMode,
    /// Adam first-moment decay. Default 0.9.
    pub adam_beta1: f64,
    /// Adam second-moment decay. Default 0.999.
    pub adam_beta2: f64,
    /// Adam epsilon. Default 1e-5 (PPO's, cleanrl and MAPPO).
    pub adam_eps: f64,
    /// Threads each minibatch's chunks of `CHUNK_ROWS` world-steps are computed on (0: one per
    /// core). The same bits for any count: the chunks do not depend on it, and their gradients
    /// and sums are added in chunk order. Default 1.
    pub threads: usize,
    /// Normalize every feature of the observations by its running mean and variance before
    /// the actor and the value see it (the joint observation's `N * d` features, so agent
    /// `i`'s actor input uses agent `i`'s statistics; the one-hot index is left as it is).
    /// The statistics merge every rollout step's observations (f64, Chan et al.'s parallel
    /// Welford update), are saved with the learner, are frozen while evaluating or playing,
    /// and keep updating in a fine-tuning that starts from them. Default false (the bits of
    /// a run without it are those of chrono before it existed).
    #[serde(skip_serializing_if = "is_false")]
    pub obs_norm: bool,
    /// With `obs-norm`, each normalized feature is clipped to `[-obs-clip, obs-clip]`
    /// standard deviations. Default 10 (Stable-Baselines3's `VecNormalize`).
    #[serde(skip_serializing_if = "is_default_obs_clip")]
    pub obs_clip: f64,
    /// Scale the value's targets by running statistics of the returns (`"running"` or
    /// `"popart"`, [`ValueNorm`]); `value-clip` stays in return units. Default `"off"`.
    #[serde(skip_serializing_if = "ValueNorm::is_off")]
    pub value_norm: ValueNorm,
}

impl Default for MappoConfig {
    fn default() -> Self {
        MappoConfig {
            hidden: 64,
            envs: 1024,
            rollout_steps: 25,
            epochs: 4,
            minibatches: 4,
            actor_lr: 1e-3,
            value_lr: 1e-3,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            value_clip: 10.0,
            entropy_coef: 0.0,
            max_grad_norm: 0.5,
            normalize_advantages: true,
            log_std_init: -0.5,
            actor_output_scale: 0.01,
            reward: RewardMode::Own,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-5,
            threads: 1,
            obs_norm: false,
            obs_clip: DEFAULT_OBS_CLIP,
            value_norm: ValueNorm::Off,
        }
    }
}

impl MappoConfig {
    /// Reject impossible values with an error naming the field.
    pub fn validate(&self) -> Result<()> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        check((1..=65_536).contains(&self.hidden), "mappo.hidden", self.hidden, "must be in [1, 65536]")?;
        check((1..=1 << 20).contains(&self.envs), "mappo.envs", self.envs, "must be in [1, 1048576]")?;
        check(self.threads <= 1024, "mappo.threads", self.threads, "must be in [0, 1024] (0: one per core)")?;
        check(self.rollout_steps >= 1, "mappo.rollout-steps", self.rollout_steps, "must be >= 1")?;
        check(self.epochs >= 1, "mappo.epochs", self.epochs, "must be >= 1")?;
        check(
            self.minibatches >= 1 && self.minibatches <= self.envs * self.rollout_steps,
            "mappo.minibatches",
            self.minibatches,
            format!("must be in [1, envs * rollout-steps = {}]", self.envs * self.rollout_steps),
        )?;
        check(pos(self.actor_lr), "mappo.actor-lr", self.actor_lr, "must be finite and > 0")?;
        check(pos(self.value_lr), "mappo.value-lr", self.value_lr, "must be finite and > 0")?;
        check((0.0..1.0).contains(&self.gamma), "mappo.gamma", self.gamma, "must be in [0, 1)")?;
        check((0.0..=1.0).contains(&self.gae_lambda), "mappo.gae-lambda", self.gae_lambda, "must be in [0, 1]")?;
        check(self.clip > 0.0 && self.clip < 1.0, "mappo.clip", self.clip, "must be in (0, 1)")?;
        check(nonneg(self.value_clip), "mappo.value-clip", self.value_clip, "must be finite and >= 0 (0 disables)")?;
        check(nonneg(self.entropy_coef), "mappo.entropy-coef", self.entropy_coef, "must be finite and >= 0")?;
        check(
            nonneg(self.max_grad_norm),
            "mappo.max-grad-norm",
            self.max_grad_norm,
            "must be finite and >= 0 (0 disables)",
        )?;
        check(
            self.log_std_init.is_finite() && (-10.0..=2.0).contains(&self.log_std_init),
            "mappo.log-std-init",
            self.log_std_init,
            "must be in [-10, 2]",
        )?;
        check(
            nonneg(self.actor_output_scale),
            "mappo.actor-output-scale",
            self.actor_output_scale,
            "must be finite and >= 0",
        )?;
        check((0.0..1.0).contains(&self.adam_beta1), "mappo.adam-beta1", self.adam_beta1, "must be in [0, 1)")?;
        check((0.0..1.0).contains(&self.adam_beta2), "mappo.adam-beta2", self.adam_beta2, "must be in [0, 1)")?;
        check(pos(self.adam_eps), "mappo.adam-eps", self.adam_eps, "must be finite and > 0")?;
        check(
            self.obs_clip.is_finite() && self.obs_clip > 0.0 && self.obs_clip <= 1e6,
            "mappo.obs-clip",
            self.obs_clip,
            "must be in (0, 1e6] (standard deviations)",
        )
    }

    /// The learning-rate factor for iteration `iteration` of `total`: `1 - iteration / total`
    /// with [`MappoConfig::anneal_lr`] (cleanrl's linear annealing), else 1.
    pub fn lr_scale(&self, iteration: u64, total: u64) -> f64 {
        if self.anneal_lr && total > 0 {
            1.0 - iteration.min(total) as f64 / total as f64
        } else {
            1.0
        }
    }

    /// Env steps (world steps) of one iteration: `envs * rollout-steps`.
    pub fn env_steps_per_iteration(&self) -> u64 {
        (self.envs * self.rollout_steps) as u64
    }

    /// Floating-point operations (2 per multiply-add) of the matrix products of one iteration
    /// of `n_agents` agents with `obs_dim` observation floats each: the actor's forward on every
    /// agent row of the rollout, the value's forward on every world-step (the old values), and
    /// in each epoch the forward and the parameter backward of both networks on all of them.
    /// The backward of a 3-layer MLP with inputs `a`, hidden `h` and outputs `o` is `a h + 2 h^2
    /// + 2 h o` multiply-adds per row (no input gradient for the first layer,
    /// `chrono_nn::StackedMlp::backward_params`). Not counted: the values of the final and last
    /// states (2 x `envs` rows at 25-step episodes, under 1%), biases and activations. The
    /// arithmetic the speed of an iteration is measured against (`cargo bench -p chrono-mappo`).
    pub fn matmul_flops_per_iteration(&self, n_agents: usize, obs_dim: usize) -> u64 {
        let (n, h) = (n_agents as u64, self.hidden as u64);
        let fwd = |a: u64, o: u64| a * h + h * h + h * o;
        let bwd = |a: u64, o: u64| a * h + 2 * h * h + 2 * h * o;
        let (actor_in, value_in) = (crate::layout::actor_in(n_agents, obs_dim) as u64, n * obs_dim as u64);
        let act = ACT_DIM as u64;
        let steps = self.env_steps_per_iteration();
        let rollout = steps * n * fwd(actor_in, act) + steps * fwd(value_in, n);
        let epoch =
            steps * n * (fwd(actor_in, act) + bwd(actor_in, act)) + steps * (fwd(value_in, n) + bwd(value_in, n));
        2 * (rollout + self.epochs as u64 * epoch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_iteration_of_the_preset_is_0_57_mflop_per_env_step() {
        // N = 3, 17 floats: actor 20-64-64-2 (5,504 multiply-adds forward, 9,728 backward),
        // value 51-64-64-3 (7,552 and 11,840); per env step 3 x 5,504 + 7,552 to act and get
        // the old values, and 4 epochs of 3 x 15,232 + 19,392.
        let cfg = MappoConfig { envs: 256, ..Default::default() };
        let per_step = cfg.matmul_flops_per_iteration(3, 17) / cfg.env_steps_per_iteration();
        assert_eq!(per_step, 2 * (3 * 5_504 + 7_552 + 4 * (3 * 15_232 + 19_392)));
        assert_eq!(per_step, 568_832);
    }

    #[test]
    fn defaults_are_valid_and_toml_is_strict_kebab_case() {
        MappoConfig::default().validate().unwrap();
        let cfg: MappoConfig = toml::from_str("gae-lambda = 0.9\nreward = \"team\"\n").unwrap();
        assert_eq!((cfg.gae_lambda, cfg.reward, cfg.hidden), (0.9, RewardMode::Team, 64));
        let back: MappoConfig = toml::from_str(&toml::to_string(&cfg).unwrap()).unwrap();
        assert_eq!(back, cfg);
        let err = toml::from_str::<MappoConfig>("gae_lambda = 0.9\n").unwrap_err().to_string();
        assert!(err.contains("gae_lambda"), "{err}");
    }

    #[test]
    fn each_bad_field_is_named() {
        let d = MappoConfig::default;
        let cases = [
            (MappoConfig { hidden: 0, ..d() }, "mappo.hidden = 0"),
            (MappoConfig { envs: 0, ..d() }, "mappo.envs = 0"),
            (MappoConfig { epochs: 0, ..d() }, "mappo.epochs = 0"),
            (MappoConfig { minibatches: 1 << 30, ..d() }, "mappo.minibatches = 1073741824"),
            (MappoConfig { gamma: 1.0, ..d() }, "mappo.gamma = 1"),
            (MappoConfig { gae_lambda: 1.5, ..d() }, "mappo.gae-lambda = 1.5"),
            (MappoConfig { clip: 0.0, ..d() }, "mappo.clip = 0"),
            (MappoConfig { value_clip: f64::NAN, ..d() }, "mappo.value-clip = NaN"),
            (MappoConfig { actor_lr: -1.0, ..d() }, "mappo.actor-lr = -1"),
            (MappoConfig { log_std_init: 5.0, ..d() }, "mappo.log-std-init = 5"),
            (MappoConfig { obs_clip: 0.0, ..d() }, "mappo.obs-clip = 0"),
            (MappoConfig { obs_clip: f64::INFINITY, obs_norm: true, ..d() }, "mappo.obs-clip = inf"),
        ];
        for (cfg, prefix) in cases {
            let msg = cfg.validate().unwrap_err().to_string();
            assert!(msg.starts_with(prefix), "{msg:?} should start with {prefix:?}");
        }
    }

    /// The normalization keys parse in kebab-case, refuse values of the wrong kind naming the
    /// key, and are left out of a default config's TOML (so a run directory's config.toml
    /// without them is byte-identical to one written before they existed).
    #[test]
    fn normalization_keys_parse_and_stay_out_of_default_toml() {
        let cfg: MappoConfig = toml::from_str("obs-norm = true\nobs-clip = 5.0\nvalue-norm = \"popart\"\n").unwrap();
        assert_eq!((cfg.obs_norm, cfg.obs_clip, cfg.value_norm), (true, 5.0, ValueNorm::Popart));
        let text = toml::to_string(&cfg).unwrap();
        assert!(text.contains("obs-norm = true") && text.contains("value-norm = \"popart\""), "{text}");
        assert_eq!(toml::from_str::<MappoConfig>(&text).unwrap(), cfg);
        let plain = toml::to_string(&MappoConfig::default()).unwrap();
        assert!(!plain.contains("obs-") && !plain.contains("value-norm"), "{plain}");
        for (bad, key) in [("value-norm = \"popArt\"\n", "value-norm"), ("obs-norm = 1\n", "obs-norm")] {
            let e = toml::from_str::<MappoConfig>(bad).unwrap_err().to_string();
            assert!(e.contains(key), "{bad:?}: {e}");
        }
    }

    #[test]
    fn lr_scale_anneals_linearly_to_zero() {
        let c = MappoConfig::default();
        assert_eq!([c.lr_scale(0, 4), c.lr_scale(1, 4), c.lr_scale(4, 4)], [1.0, 0.75, 0.0]);
        let flat = MappoConfig { anneal_lr: false, ..c };
        assert_eq!(flat.lr_scale(3, 4), 1.0);
    }
}
