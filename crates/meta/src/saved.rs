//! A training state's saved form: named byte blobs and a manifest, no paths and no files (the
//! caller stores them; chrono's run directory keeps them as a state folder).
//!
//! The blobs: [`THETA`] (pre-training only: theta, a chrono-maddpg checkpoint),
//! [`INCUMBENT`] (gated fine-tuning only: the last accepted networks), and per learner `k`
//! [`learner_blob`] (its networks, targets, Adam moments and step, update count: the bytes of
//! `Maddpg::save`) and [`replay_blob`] (its replay buffer, `ReplayBuffer::to_bytes`). The
//! manifest ([`StateManifest`], serde, kebab-case keys) holds the rest: the units done, the
//! wall-clock seconds, the counters of the start, the task stream's exact position, per learner
//! its env steps, episodes and three streams, and the gate's progress. Restoring rebuilds a
//! state that continues exactly as the original would have.

use std::collections::BTreeMap;

use chrono_maddpg::{Maddpg, MaddpgConfig, ReplayBuffer};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::gate::{GateProgress, GateState};
use crate::learner::{Learner, Schedule};
use crate::state::{Base, Pretraining, Shape, SingleTask, Slot, TrainState};
use crate::streams::{RngPos, Rngs};

/// The blob of pre-training's theta.
pub const THETA: &str = "theta.safetensors";
/// The blob of gated fine-tuning's incumbent.
pub const INCUMBENT: &str = "incumbent.safetensors";

/// The blob of learner `k`'s networks and optimizer state.
pub fn learner_blob(k: usize) -> String {
    format!("learner-{k}.safetensors")
}

/// The blob of learner `k`'s replay buffer.
pub fn replay_blob(k: usize) -> String {
    format!("replay-{k}.bin")
}

/// One learner's counters and streams.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct LearnerEntry {
    /// Env steps the learner took.
    pub env_steps: u64,
    /// Episodes it played.
    pub episodes: u64,
    /// Its env-reset stream.
    pub env_stream: RngPos,
    /// Its exploration-noise stream.
    pub noise_stream: RngPos,
    /// Its replay-sampling stream.
    pub replay_stream: RngPos,
}

/// Everything of a state that is not a blob. Its keys are those of a saved state's
/// `state.toml` (a caller flattens it into its own manifest, so it denies no unknown keys
/// itself).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub struct StateManifest {
    /// Units done.
    pub done: u64,
    /// Wall-clock seconds of training so far.
    pub wall_s: f64,
    /// Single-task training: the learner's updates at the start (0 when pre-training).
    pub base_updates: u64,
    /// Its env steps at the start.
    pub base_env_steps: u64,
    /// Its episodes at the start.
    pub base_episodes: u64,
    /// A pre-training state (with [`THETA`]), else a single-task one.
    pub has_theta: bool,
    /// The task stream's position.
    pub task_stream: RngPos,
    /// The learners, in slot order.
    pub learner: Vec<LearnerEntry>,
    /// Evaluation-gated fine-tuning's progress; its incumbent is [`INCUMBENT`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate: Option<GateProgress>,
}

/// A state as a manifest and named blobs, in the order [`TrainState::blobs`] gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct SavedState {
    /// The counters and stream positions.
    pub manifest: StateManifest,
    /// `(name, bytes)` of every blob.
    pub files: Vec<(String, Vec<u8>)>,
}

/// What restoring a state needs from the run's config (the blobs do not record it).
#[derive(Debug, Clone, Copy)]
pub struct StateSpec<'a> {
    /// `[maddpg]`.
    pub maddpg: &'a MaddpgConfig,
    /// `[schedule]`.
    pub schedule: &'a Schedule,
    /// Agents.
    pub n_agents: usize,
    /// Floats per observation.
    pub obs_dim: usize,
}

fn part_error(part: &str, reason: impl ToString) -> Error {
    Error::SavedState { part: part.to_string(), reason: reason.to_string() }
}

impl TrainState {
    /// The manifest of this state (everything but the blobs).
    pub fn manifest(&self) -> StateManifest {
        let (base, gate) = match &self.shape {
            Shape::SingleTask(s) => (s.base, s.gate.as_ref().map(|g| g.progress.clone())),
            Shape::Pretraining(_) => (Base::default(), None),
        };
        StateManifest {
            done: self.done,
            wall_s: self.wall_s,
            base_updates: base.updates,
            base_env_steps: base.env_steps,
            base_episodes: base.episodes,
            has_theta: matches!(self.shape, Shape::Pretraining(_)),
            task_stream: RngPos::of(&self.tasks),
            learner: self
                .slots()
                .iter()
                .map(|s| LearnerEntry {
                    env_steps: s.learner.env_steps,
                    episodes: s.learner.episodes,
                    env_stream: RngPos::of(&s.rngs.env),
                    noise_stream: RngPos::of(&s.rngs.noise),
                    replay_stream: RngPos::of(&s.rngs.replay),
                })
                .collect(),
            gate,
        }
    }

    /// The blobs of this state, `(name, bytes)`, each serialized only when the iterator reaches
    /// it (a caller that writes them one by one holds one replay buffer's bytes at a time):
    /// theta or the incumbent if the shape has one, then per learner its networks and its
    /// replay buffer.
    pub fn blobs(&self) -> impl Iterator<Item = Result<(String, Vec<u8>)>> + '_ {
        let nets = match &self.shape {
            Shape::Pretraining(p) => Some((THETA, &p.theta)),
            Shape::SingleTask(s) => s.gate.as_ref().map(|g| (INCUMBENT, &g.incumbent)),
        };
        let slots = self.slots();
        let head = nets.into_iter().map(|(name, m)| Ok((name.to_string(), m.to_bytes()?)));
        let per_learner = (0..2 * slots.len()).map(move |i| {
            let (k, learner) = (i / 2, &slots[i / 2].learner);
            Ok(if i % 2 == 0 {
                (learner_blob(k), learner.maddpg.to_bytes()?)
            } else {
                (replay_blob(k), learner.replay.to_bytes())
            })
        });
        head.chain(per_learner)
    }

    /// The whole saved form: [`TrainState::manifest`] and every blob of [`TrainState::blobs`].
    pub fn to_saved(&self) -> Result<SavedState> {
        Ok(SavedState { manifest: self.manifest(), files: self.blobs().collect::<Result<_>>()? })
    }

    /// Rebuild the state `manifest` and `files` (blob name to bytes; other names are ignored)
    /// describe, checked against `spec`. A missing blob, a blob that does not parse or does
    /// not fit the config, or a manifest that contradicts itself is an
    /// [`Error::SavedState`] naming the part.
    pub fn from_saved(
        manifest: &StateManifest,
        files: &BTreeMap<String, Vec<u8>>,
        spec: &StateSpec<'_>,
    ) -> Result<TrainState> {
        let m = manifest;
        let blob = |name: &str| files.get(name).ok_or_else(|| part_error(name, "missing from the saved state"));
        let maddpg = |name: &str| -> Result<Maddpg> {
            Maddpg::from_bytes(spec.maddpg, blob(name)?, spec.n_agents, spec.obs_dim).map_err(|e| part_error(name, e))
        };
        let mut slots = Vec::with_capacity(m.learner.len());
        for (k, l) in m.learner.iter().enumerate() {
            let net = maddpg(&learner_blob(k))?;
            let name = replay_blob(k);
            let replay = ReplayBuffer::from_bytes(blob(&name)?).map_err(|e| part_error(&name, e))?;
            let learner = Learner::from_parts(net, replay, spec.schedule.clone(), l.env_steps, l.episodes)
                .map_err(|e| part_error(&format!("learner {k}"), e))?;
            let rngs = Rngs { env: l.env_stream.rng(), noise: l.noise_stream.rng(), replay: l.replay_stream.rng() };
            slots.push(Slot { learner, rngs });
        }
        let shape = if m.has_theta {
            if m.gate.is_some() {
                return Err(part_error("gate", "a pre-training state has no gate"));
            }
            if slots.is_empty() {
                return Err(part_error("learner", "a pre-training state has at least one learner, this one none"));
            }
            Shape::Pretraining(Pretraining { slots, theta: maddpg(THETA)? })
        } else {
            let n = slots.len();
            let Some(slot) = slots.pop().filter(|_| n == 1) else {
                return Err(part_error("learner", format!("a single-task state has one learner, this one {n}")));
            };
            let gate = match &m.gate {
                None => None,
                Some(progress) => Some(GateState { incumbent: maddpg(INCUMBENT)?, progress: progress.clone() }),
            };
            let base = Base { updates: m.base_updates, env_steps: m.base_env_steps, episodes: m.base_episodes };
            Shape::SingleTask(SingleTask { slot, base, gate })
        };
        Ok(TrainState { done: m.done, tasks: m.task_stream.rng(), wall_s: m.wall_s, shape })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Method;
    use crate::streams::{stream, Stream};
    use chrono_env::{Env, EnvConfig, Rollout, Task};
    use rand::Rng;

    fn spec_parts() -> (MaddpgConfig, Schedule) {
        let cfg = MaddpgConfig { hidden: 8, batch_size: 16, replay_capacity: 60, ..Default::default() };
        (cfg, Schedule { warmup: 30, update_every: 3, ..Schedule::default() })
    }

    fn env() -> Env {
        EnvConfig::default().init(Task::from_index(3, 4).unwrap()).unwrap()
    }

    fn learner(env: &Env) -> Learner {
        let (cfg, schedule) = spec_parts();
        let maddpg = cfg.init(3, env.obs_dim(), &mut stream(5, Stream::Init, 0)).unwrap();
        Learner::new(maddpg, schedule).unwrap()
    }

    /// `episodes` exploring episodes of learner `k`, so its networks, replay buffer (past its
    /// capacity: the ring wraps) and streams move; and a draw from the task stream.
    fn play(state: &mut TrainState, k: usize, episodes: u64, env: &mut Env) {
        let mut rollout = Rollout::new(env);
        let slot = match &mut state.shape {
            Shape::SingleTask(s) => &mut s.slot,
            Shape::Pretraining(p) => &mut p.slots[k],
        };
        for _ in 0..episodes {
            slot.learner.train_episode(env, &mut rollout, &mut slot.rngs).unwrap();
        }
        let _: u32 = state.tasks.random();
        state.done += episodes;
        state.wall_s += 0.25;
    }

    fn files_of(saved: &SavedState) -> BTreeMap<String, Vec<u8>> {
        saved.files.iter().cloned().collect()
    }

    /// `state` saved and restored saves as the same manifest and blobs, and keeps training
    /// exactly as the original does.
    fn assert_round_trip(mut state: TrainState, env: &mut Env) -> TrainState {
        let (cfg, schedule) = spec_parts();
        let spec = StateSpec { maddpg: &cfg, schedule: &schedule, n_agents: 3, obs_dim: env.obs_dim() };
        let saved = state.to_saved().unwrap();
        let mut back = TrainState::from_saved(&saved.manifest, &files_of(&saved), &spec).unwrap();
        assert_eq!(back.to_saved().unwrap(), saved);
        assert_eq!(RngPos::of(&back.tasks), RngPos::of(&state.tasks));
        for (a, b) in back.slots().iter().zip(state.slots()) {
            assert_eq!(a.rngs.noise, b.rngs.noise);
            assert_eq!(a.learner.policy.noise_std(), b.learner.policy.noise_std(), "the acting noise");
            let obs: Vec<f32> = (0..3 * env.obs_dim()).map(|i| (i as f32 * 0.37).sin()).collect();
            let (mut x, mut y) = (vec![0.0; 6], vec![0.0; 6]);
            a.learner.greedy_policy().act_deterministic(&obs, &mut x).unwrap();
            b.learner.greedy_policy().act_deterministic(&obs, &mut y).unwrap();
            assert_eq!(x, y, "the acting policy");
        }
        // The same future: one more episode each, then the same bits.
        play(&mut state, 0, 1, &mut env.clone());
        play(&mut back, 0, 1, &mut env.clone());
        assert_eq!(back.to_saved().unwrap(), state.to_saved().unwrap());
        back
    }

    #[test]
    fn a_single_task_state_round_trips_exactly() {
        let mut env = env();
        let mut state = TrainState::train(learner(&env), 9);
        play(&mut state, 0, 3, &mut env);
        let saved = state.to_saved().unwrap();
        let names: Vec<&str> = saved.files.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["learner-0.safetensors", "replay-0.bin"]);
        assert!(!saved.manifest.has_theta && saved.manifest.gate.is_none());
        assert_eq!(saved.manifest.learner[0].env_steps, 75);
        let back = assert_round_trip(state, &mut env);
        assert!(matches!(back.shape, Shape::SingleTask(SingleTask { gate: None, .. })));
    }

    #[test]
    fn a_gated_state_round_trips_with_its_incumbent_and_progress() {
        let mut env = env();
        let mut state = TrainState::train(learner(&env), 9);
        play(&mut state, 0, 2, &mut env);
        let Shape::SingleTask(s) = &mut state.shape else { unreachable!() };
        let mut g = GateState::new(&s.slot.learner);
        g.progress =
            GateProgress { gates: 2, played: 9, phase: 3, candidate_sum: -4.5, incumbent_sum: -1.25, accepted: 1 };
        g.incumbent.params_mut()[0] += 1.0;
        s.gate = Some(g);
        s.base = Base { updates: 7, env_steps: 11, episodes: 13 };
        let saved = state.to_saved().unwrap();
        assert_eq!(saved.files[0].0, INCUMBENT);
        let back = assert_round_trip(state, &mut env);
        let Shape::SingleTask(s) = &back.shape else { panic!("shape") };
        assert_eq!(s.base, Base { updates: 7, env_steps: 11, episodes: 13 });
        assert_eq!(s.gate.as_ref().unwrap().progress.phase, 3);
    }

    #[test]
    fn a_pretraining_state_round_trips_with_theta_and_every_learner() {
        let mut env = env();
        let mut state = TrainState::pretrain(Method::Meta, learner(&env), 3, 9);
        play(&mut state, 1, 2, &mut env);
        let Shape::Pretraining(p) = &mut state.shape else { unreachable!() };
        p.theta.params_mut()[3] = 0.5;
        let saved = state.to_saved().unwrap();
        let names: Vec<&str> = saved.files.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names[0], THETA);
        assert_eq!(names.len(), 1 + 2 * 3);
        assert!(saved.manifest.has_theta);
        let back = assert_round_trip(state, &mut env);
        let Shape::Pretraining(p) = &back.shape else { panic!("shape") };
        assert_eq!((p.slots.len(), p.theta.params()[3]), (3, 0.5));
        assert_eq!((p.slots[0].learner.episodes, p.slots[1].learner.episodes, p.slots[2].learner.episodes), (1, 2, 0));
    }

    #[test]
    fn a_missing_or_damaged_part_is_an_error_naming_it() {
        let mut env = env();
        let (cfg, schedule) = spec_parts();
        let spec = StateSpec { maddpg: &cfg, schedule: &schedule, n_agents: 3, obs_dim: env.obs_dim() };
        let mut state = TrainState::train(learner(&env), 9);
        play(&mut state, 0, 1, &mut env);
        let saved = state.to_saved().unwrap();
        let err = |m: &StateManifest, f: &BTreeMap<String, Vec<u8>>| match TrainState::from_saved(m, f, &spec) {
            Err(e @ Error::SavedState { .. }) => e.to_string(),
            Err(e) => panic!("expected a saved-state error, got {e}"),
            Ok(_) => panic!("expected an error"),
        };
        let mut files = files_of(&saved);
        files.remove("replay-0.bin");
        assert_eq!(err(&saved.manifest, &files), "replay-0.bin: missing from the saved state");
        let mut files = files_of(&saved);
        files.get_mut("replay-0.bin").unwrap().pop();
        assert!(err(&saved.manifest, &files).starts_with("replay-0.bin: replay buffer: "));
        let mut files = files_of(&saved);
        files.get_mut("learner-0.safetensors").unwrap().truncate(100);
        assert!(err(&saved.manifest, &files).starts_with("learner-0.safetensors: checkpoint bytes: "));
        // The manifest disagrees with itself or with the blobs.
        let theta = StateManifest { has_theta: true, ..saved.manifest.clone() };
        assert_eq!(err(&theta, &files_of(&saved)), "theta.safetensors: missing from the saved state");
        let gated = StateManifest { gate: Some(GateProgress::default()), ..saved.manifest.clone() };
        assert_eq!(err(&gated, &files_of(&saved)), "incumbent.safetensors: missing from the saved state");
        let two = StateManifest { learner: vec![saved.manifest.learner[0].clone(); 2], ..saved.manifest.clone() };
        let mut files = files_of(&saved);
        for ext in ["safetensors", "bin"] {
            let (from, to) = if ext == "bin" {
                ("replay-0.bin", "replay-1.bin")
            } else {
                ("learner-0.safetensors", "learner-1.safetensors")
            };
            files.insert(to.into(), files[from].clone());
        }
        assert!(err(&two, &files).contains("a single-task state has one learner, this one 2"));
        // Another config: the networks do not fit it.
        let wide = MaddpgConfig { hidden: 16, ..cfg.clone() };
        let e = TrainState::from_saved(&saved.manifest, &files_of(&saved), &StateSpec { maddpg: &wide, ..spec });
        assert!(e.unwrap_err().to_string().starts_with("learner-0.safetensors: "));
    }

    #[test]
    fn the_manifest_keeps_the_keys_of_saved_states() {
        let env = env();
        let state = TrainState::pretrain(Method::Dr, learner(&env), 3, 9);
        let text = toml::to_string(&state.manifest()).unwrap();
        for key in ["done = 0", "wall-s = 0.0", "base-updates = 0", "has-theta = true", "[task-stream]", "[[learner]]"]
        {
            assert!(text.contains(key), "{key} in {text}");
        }
        for key in ["env-steps = 0", "[learner.env-stream]", "[learner.noise-stream]", "[learner.replay-stream]"] {
            assert!(text.contains(key), "{key} in {text}");
        }
        assert!(!text.contains("gate"), "no gate table when not gated: {text}");
        // A manifest as saved states hold it (with the keys of the folder around it) parses.
        let old = r#"
format = "chrono-state/1"
command = "eval"
kind = "finetune"
csv-rows = 3
done = 10
wall-s = 1.5
base-updates = 4
base-env-steps = 5
base-episodes = 6
has-theta = false

[task-stream]
seed = "0900000000000000000000000000000000000000000000000000000000000000"
stream = 17179869184
word-pos = "12"

[[learner]]
env-steps = 250
episodes = 10

[learner.env-stream]
seed = "0900000000000000000000000000000000000000000000000000000000000000"
stream = 4294967296
word-pos = "0"

[learner.noise-stream]
seed = "0900000000000000000000000000000000000000000000000000000000000000"
stream = 8589934592
word-pos = "1500"

[learner.replay-stream]
seed = "0900000000000000000000000000000000000000000000000000000000000000"
stream = 12884901888
word-pos = "340282366920938463463374607431768211455"

[gate]
gates = 1
played = 10
phase = 0
candidate-sum = 0.0
incumbent-sum = 0.0
accepted = 1

[[file]]
name = "config.toml"
bytes = 10
hash = "0000000000000000"
"#;
        let m: StateManifest = toml::from_str(old).unwrap();
        assert_eq!((m.done, m.base_env_steps, m.learner[0].episodes), (10, 5, 10));
        assert_eq!(m.learner[0].replay_stream.word_pos, u128::MAX);
        assert_eq!(m.task_stream.seed[0], 9);
        assert_eq!(m.gate.as_ref().map(|g| g.accepted), Some(1));
    }
}
