//! Named random streams derived from one run seed. Each is a ChaCha8 stream of the seed, so the
//! streams never overlap and adding draws to one never shifts another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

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

/// The exact position of a ChaCha8 stream: its key, stream id and word position (rand_chacha's
/// `get_seed`, `get_stream`, `get_word_pos`). [`RngPos::rng`] rebuilds a generator that draws
/// exactly what the original would have drawn next. In a saved state's manifest it is a table
/// `{ seed = "<64 hex digits>", stream = <u64>, word-pos = "<decimal u128>" }` (a u128 does not
/// fit a TOML integer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "SavedPos", into = "SavedPos")]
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

/// [`RngPos`] as a manifest writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct SavedPos {
    /// The key, 64 hex digits.
    seed: String,
    stream: u64,
    /// Decimal.
    word_pos: String,
}

impl From<RngPos> for SavedPos {
    fn from(p: RngPos) -> Self {
        SavedPos {
            seed: p.seed.iter().map(|b| format!("{b:02x}")).collect(),
            stream: p.stream,
            word_pos: p.word_pos.to_string(),
        }
    }
}

impl TryFrom<SavedPos> for RngPos {
    type Error = String;

    fn try_from(s: SavedPos) -> Result<Self, String> {
        let hex = s.seed.as_bytes();
        if hex.len() != 64 || !s.seed.is_ascii() {
            return Err(format!("stream seed {:?}: expected 64 hex digits", s.seed));
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&s.seed[2 * i..2 * i + 2], 16)
                .map_err(|_| format!("stream seed {:?}: expected 64 hex digits", s.seed))?;
        }
        let word_pos =
            s.word_pos.parse().map_err(|_| format!("stream word-pos {:?}: expected a decimal u128", s.word_pos))?;
        Ok(RngPos { seed, stream: s.stream, word_pos })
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

    #[test]
    fn a_position_survives_its_manifest_form_and_a_bad_one_is_named() {
        let mut r = stream(3, Stream::Replay, 1);
        let _ = r.next_u32();
        let pos = RngPos::of(&r);
        let saved = SavedPos::from(pos);
        assert_eq!(saved.seed.len(), 64);
        assert_eq!(saved.word_pos, "1");
        assert_eq!(RngPos::try_from(saved.clone()).unwrap(), pos);
        let short = SavedPos { seed: "ab".into(), ..saved.clone() };
        assert!(RngPos::try_from(short).unwrap_err().contains("64 hex digits"));
        let bad = SavedPos { word_pos: "-1".into(), ..saved };
        assert!(RngPos::try_from(bad).unwrap_err().contains("word-pos \"-1\""));
    }
}
