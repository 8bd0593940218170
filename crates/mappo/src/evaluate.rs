//! Evaluation of a batched policy on fixed episodes: world `k` of a batch plays evaluation
//! episode `k` (its reset stream is `chrono_meta`'s `EvalConfig::episode_rng(k)`, given here as
//! a seed: ChaCha8 stream `k` of it), so a learned actor and a reference policy (the scripted
//! controller through [`chrono_env::PerWorld`]) are compared on the same episodes that
//! chrono's single-world evaluation plays.

use chrono_env::{BatchEnv, BatchPolicy, BatchRollout, EnvConfig, Task};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;

/// The team return of each of `episodes` fixed episodes of `task` (episode `k` reset from
/// ChaCha8 stream `k` of `seed`), played by `policy` (drawing from a stream of `seed` that no
/// reset uses, for stochastic policies).
pub fn evaluate_batched<P: BatchPolicy>(
    cfg: &EnvConfig,
    task: Task,
    episodes: usize,
    seed: u64,
    policy: &mut P,
) -> Result<Vec<f64>> {
    let mut env = BatchEnv::new(cfg, task, episodes, seed).map_err(|e| crate::Error::Mismatch {
        what: "evaluation env",
        expected: "a valid batched env".into(),
        got: e.to_string(),
    })?;
    for k in 0..episodes {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(k as u64);
        env.set_env_rng(k, r).map_err(|e| crate::Error::Mismatch {
            what: "evaluation env",
            expected: "world index".into(),
            got: e.to_string(),
        })?;
    }
    let mut ro = BatchRollout::new(&env);
    ro.reset(&mut env);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(u64::MAX);
    let mut stats = ro.run(&mut env, cfg.scenario.episode_len, policy, &mut (), &mut rng);
    Ok(std::mem::take(&mut stats.episode_returns))
}
