//! Named random streams derived from one run seed. Each is a ChaCha8 stream of the seed, so the
//! streams never overlap and adding draws to one never shifts another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The independent random streams of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Initial weights.
    Init = 0,
    /// Env resets of training episodes.
    EnvReset = 1,
    /// Exploration noise.
    Noise = 2,
    /// Replay sampling.
    Replay = 3,
    /// Task sampling (META, DR).
    Tasks = 4,
    /// Env resets of evaluation-gated fine-tuning's comparison episodes (crate::gate); `sub`
    /// is `gate << 16 | episode`, so the two policies a gate compares play the same resets.
    Gate = 5,
}

/// The stream `s` of run seed `seed`; `sub` separates parallel copies (inner loop slots).
pub fn stream(seed: u64, s: Stream, sub: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(((s as u64) << 32) | sub);
    r
}

/// Every stream a learner draws from while it trains.
#[derive(Debug, Clone)]
pub struct Rngs {
    /// Env resets.
    pub env: ChaCha8Rng,
    /// Exploration noise.
    pub noise: ChaCha8Rng,
    /// Replay sampling.
    pub replay: ChaCha8Rng,
}

impl Rngs {
    /// The training streams of `seed` (copy `sub`).
    pub fn new(seed: u64, sub: u64) -> Self {
        Rngs {
            env: stream(seed, Stream::EnvReset, sub),
            noise: stream(seed, Stream::Noise, sub),
            replay: stream(seed, Stream::Replay, sub),
        }
    }
}
