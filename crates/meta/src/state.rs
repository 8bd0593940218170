//! The whole state of a training run between two units (episodes, or epochs of pre-training):
//! everything [`crate::train_from`] and [`crate::pretrain_from`] need to continue exactly as if
//! they had never stopped. The library only holds it; writing it to files is the caller's (the
//! CLI's `state` module), and a [`crate::Reporter`] is handed it after every unit.

use chrono_maddpg::Maddpg;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::gate::GateState;
use crate::learner::Learner;
use crate::pretrain::Method;
use crate::streams::{stream, Rngs, Stream};

/// The exact position of a ChaCha8 stream: its key, stream id and word position (rand_chacha's
/// `get_seed`, `get_stream`, `get_word_pos`). [`RngPos::rng`] rebuilds a generator that draws
/// exactly what the original would have drawn next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RngPos {
    /// The 256-bit key.
    pub seed: [u8; 32],
    /// The stream id.
    pub stream: u64,
    /// 32-bit words consumed.
    pub word_pos: u128,
}

impl RngPos {
    /// Where `rng` is.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        RngPos { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos() }
    }

    /// A generator at this position.
    pub fn rng(&self) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos);
        r
    }
}

/// One learner with the streams it trains from.
#[derive(Debug, Clone)]
pub struct Slot {
    /// Networks, Adam state, replay buffer, counters.
    pub learner: Learner,
    /// Env-reset, noise and replay streams.
    pub rngs: Rngs,
}

/// Counters at the start of a training call, so rows count from there (a fine-tuned checkpoint
/// arrives with its pre-training updates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Base {
    /// Gradient updates of the learner at the start.
    pub updates: u64,
    /// Env steps of the learner at the start.
    pub env_steps: u64,
    /// Episodes of the learner at the start.
    pub episodes: u64,
}

/// Everything that changes while a run trains.
#[derive(Debug, Clone)]
pub struct TrainState {
    /// Units completed: episodes (single-task training, fine-tuning) or epochs (pre-training).
    pub done: u64,
    /// The learners: one for single-task training and DR, one per training task for META.
    pub slots: Vec<Slot>,
    /// Pre-training only: theta (META) or a copy of the DR learner's networks.
    pub theta: Option<Maddpg>,
    /// The task-sampling stream (DR and META epochs, multi-task training).
    pub tasks: ChaCha8Rng,
    /// Single-task training: the learner's counters when training started.
    pub base: Base,
    /// Wall-clock seconds spent training so far, over every session of the run.
    pub wall_s: f64,
    /// Evaluation-gated fine-tuning's incumbent and progress (crate::gate); `None` when not gated.
    pub gate: Option<GateState>,
}

impl TrainState {
    /// The start of single-task training (or fine-tuning) of `learner` with run seed `seed`.
    pub fn train(learner: Learner, seed: u64) -> Self {
        let base = Base { updates: learner.maddpg.updates(), env_steps: learner.env_steps, episodes: learner.episodes };
        TrainState {
            done: 0,
            slots: vec![Slot { learner, rngs: Rngs::new(seed, 0) }],
            theta: None,
            tasks: stream(seed, Stream::Tasks, 0),
            base,
            wall_s: 0.0,
            gate: None,
        }
    }

    /// The start of pre-training from `learner` (fresh weights, empty replay) on `n_tasks`
    /// training tasks: META has one slot per task (its replay buffer, targets and Adam state
    /// persist across epochs), DR one.
    pub fn pretrain(method: Method, learner: Learner, n_tasks: usize, seed: u64) -> Self {
        let n_slots = if method == Method::Meta { n_tasks } else { 1 };
        let slots =
            (0..n_slots).map(|t| Slot { learner: learner.clone(), rngs: Rngs::new(seed, 1 + t as u64) }).collect();
        TrainState {
            done: 0,
            slots,
            theta: Some(learner.maddpg),
            tasks: stream(seed, Stream::Tasks, 0),
            base: Base::default(),
            wall_s: 0.0,
            gate: None,
        }
    }

    /// Env steps of all learners.
    pub fn env_steps(&self) -> u64 {
        self.slots.iter().map(|s| s.learner.env_steps).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, RngCore};

    #[test]
    fn a_stream_resumes_where_it_was() {
        let mut r = stream(7, Stream::Noise, 3);
        // An odd number of 32-bit words, so the position is inside a 64-bit draw's block.
        let _ = r.next_u32();
        for _ in 0..100 {
            let _: f64 = r.random();
        }
        let pos = RngPos::of(&r);
        let mut back = pos.rng();
        assert_eq!(back, r);
        let a: Vec<u64> = (0..50).map(|_| r.next_u64()).collect();
        let b: Vec<u64> = (0..50).map(|_| back.next_u64()).collect();
        assert_eq!(a, b);
    }
}
