//! chrono-mappo end to end on the batched world: the same seed gives the same bits, and a short
//! run on task 4 (beta 1) improves clearly over its start on the fixed evaluation episodes.

use chrono_env::{BatchEnv, BatchRollout, EnvConfig, Task};
use chrono_mappo::{evaluate_batched, Mappo, MappoConfig, ValueNorm};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// chrono's evaluation seed (`chrono_meta::EvalConfig`'s default).
const EVAL_SEED: u64 = 20_230_916;

fn one_thread() {
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        std::env::set_var(var, "1");
    }
}

/// `iterations` iterations of `cfg` on task 4 from seed `seed`; the learner after them and the
/// mean training return of the last iteration.
fn train(cfg: &MappoConfig, seed: u64, iterations: u64) -> (Mappo, f64) {
    let task = Task::from_index(3, 4).unwrap();
    let mut learner = cfg.init(3, chrono_env::obs_dim(3), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let mut env = BatchEnv::new(&EnvConfig::default(), task, cfg.envs, seed).unwrap();
    env.keep_final_obs(true);
    let mut ro = BatchRollout::new(&env);
    ro.reset(&mut env);
    let (mut prng, mut mrng) = (ChaCha8Rng::seed_from_u64(seed + 1), ChaCha8Rng::seed_from_u64(seed + 2));
    let mut last = f64::NAN;
    for it in 0..iterations {
        learner.set_lr_scale(cfg.lr_scale(it, iterations));
        let s = learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).unwrap();
        assert_eq!(s.env_steps, (cfg.envs * cfg.rollout_steps) as u64);
        assert_eq!(s.updates, (cfg.epochs * cfg.minibatches) as u64);
        assert!(s.policy_loss.is_finite() && s.value_loss.is_finite(), "iteration {it}: {s:?}");
        last = s.mean_return().unwrap();
    }
    (learner, last)
}

fn eval(learner: &Mappo) -> f64 {
    let task = Task::from_index(3, 4).unwrap();
    let r = evaluate_batched(&EnvConfig::default(), task, 100, EVAL_SEED, &mut learner.actor(true).unwrap()).unwrap();
    r.iter().sum::<f64>() / r.len() as f64
}

#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    one_thread();
    let cfg = MappoConfig { envs: 32, hidden: 16, epochs: 2, minibatches: 2, ..Default::default() };
    let (a, ra) = train(&cfg, 5, 3);
    let (b, rb) = train(&cfg, 5, 3);
    let (c, _) = train(&cfg, 6, 3);
    assert_eq!(a.to_bytes().unwrap(), b.to_bytes().unwrap(), "same seed: same weights, moments, counters");
    assert_eq!(ra.to_bits(), rb.to_bits());
    assert_ne!(a.params(), c.params());
    // What was saved loads back exactly.
    let restored = Mappo::from_bytes(&cfg, &a.to_bytes().unwrap(), 3, chrono_env::obs_dim(3)).unwrap();
    assert_eq!(restored.params(), a.params());
    assert_eq!((restored.iterations(), restored.updates(), restored.adam().step), (3, 12, 12));
}

/// The rollout and the update on several threads give the bits of one: the actor's forward
/// and each minibatch are cut into the same chunks whatever the thread count, and what the
/// chunks give is put together in chunk order.
#[test]
fn any_thread_count_gives_the_same_bits() {
    one_thread();
    // 160 worlds: the rollout's forward in chunks of 64, 64 and 32 worlds; x 25 steps in 2
    // minibatches: 2,000 world-steps, 16 chunks each.
    let cfg = |threads| MappoConfig { envs: 160, hidden: 16, epochs: 2, minibatches: 2, threads, ..Default::default() };
    let (one, r1) = train(&cfg(1), 9, 3);
    for threads in [2, 3, 0] {
        let (many, r) = train(&cfg(threads), 9, 3);
        assert_eq!(many.to_bytes().unwrap(), one.to_bytes().unwrap(), "{threads} threads");
        assert_eq!(r.to_bits(), r1.to_bits(), "{threads} threads");
    }
}

/// About 10 s of training on one core: the deterministic actor's return on the 100 fixed
/// evaluation episodes rises far above its start (about -95, standing still) towards the
/// scripted controller's (-22.6 on these episodes).
#[test]
fn short_run_on_task_4_improves_clearly() {
    one_thread();
    let cfg = MappoConfig { envs: 256, ..Default::default() };
    let start = {
        let l = cfg.init(3, chrono_env::obs_dim(3), &mut ChaCha8Rng::seed_from_u64(11)).unwrap();
        eval(&l)
    };
    let (learner, _) = train(&cfg, 11, 60);
    let end = eval(&learner);
    assert!(end > start + 30.0, "evaluation return {start:.2} -> {end:.2}");
}

/// A held actor (the value warm-up): an iteration leaves the actor's parameters and Adam
/// moments as they were and moves only the value; released, the actor learns again.
#[test]
fn a_held_actor_keeps_its_bits_while_the_value_learns() {
    one_thread();
    let cfg = MappoConfig { envs: 32, hidden: 16, epochs: 2, minibatches: 2, ..Default::default() };
    let (mut learner, _) = train(&cfg, 7, 1);
    let task = Task::from_index(3, 4).unwrap();
    let mut env = BatchEnv::new(&EnvConfig::default(), task, cfg.envs, 8).unwrap();
    env.keep_final_obs(true);
    let mut ro = BatchRollout::new(&env);
    ro.reset(&mut env);
    let (mut prng, mut mrng) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(10));
    let value_at = learner.layout().specs.iter().position(|s| s.name.starts_with("value.")).unwrap();
    let split = learner.layout().specs[value_at].offset;
    let before = learner.clone();
    learner.set_actor_updates(false);
    let s = learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).unwrap();
    assert_eq!(s.updates, 4);
    assert_eq!(learner.params()[..split], before.params()[..split], "the held actor moved");
    assert_eq!(learner.adam().m[..split], before.adam().m[..split], "the held actor's moments moved");
    assert_ne!(learner.params()[split..], before.params()[split..], "the value did not learn");
    learner.set_actor_updates(true);
    learner.iterate(&mut env, &mut ro, &mut prng, &mut mrng).unwrap();
    assert_ne!(learner.params()[..split], before.params()[..split], "the released actor did not learn");
}

/// FNV-1a, 64 bit, of `bytes`.
fn fnv1a(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3));
    format!("{h:016x}")
}

/// With every normalization off (the default), training keeps the bits it had before the
/// normalizations were built: the learner's bytes after a short run, pinned on the AVX2/FMA
/// kernel path (another path's products differ in their last bits and are not compared).
#[test]
fn the_default_config_keeps_its_pinned_bits() {
    one_thread();
    let cfg = MappoConfig { envs: 32, hidden: 16, epochs: 2, minibatches: 2, ..Default::default() };
    let (a, r) = train(&cfg, 5, 4);
    let got = format!("{} {:016x}", fnv1a(&a.to_bytes().unwrap()), r.to_bits());
    match chrono_nn::KernelPath::detect() {
        chrono_nn::KernelPath::X86Avx2Fma => assert_eq!(got, "ae7c4a76f55aefd5 c05853cfd603376a"),
        other => eprintln!("kernel path {other}: no pinned digest, got {got}"),
    }
}

/// Both normalizations on, for the tests below.
fn normalized(threads: usize) -> MappoConfig {
    MappoConfig {
        envs: 32,
        hidden: 16,
        epochs: 2,
        minibatches: 2,
        threads,
        obs_norm: true,
        value_norm: ValueNorm::Popart,
        ..Default::default()
    }
}

/// A learner with its worlds and streams, stepped `iterations` more times from where it is.
struct Run {
    learner: Mappo,
    env: BatchEnv,
    ro: BatchRollout,
    prng: ChaCha8Rng,
    mrng: ChaCha8Rng,
}

impl Run {
    fn new(cfg: &MappoConfig, seed: u64) -> Run {
        let task = Task::from_index(3, 3).unwrap();
        let learner = cfg.init(3, chrono_env::obs_dim(3), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let mut env = BatchEnv::new(&EnvConfig::default(), task, cfg.envs, seed).unwrap();
        env.keep_final_obs(true);
        let mut ro = BatchRollout::new(&env);
        ro.reset(&mut env);
        let (prng, mrng) = (ChaCha8Rng::seed_from_u64(seed + 1), ChaCha8Rng::seed_from_u64(seed + 2));
        Run { learner, env, ro, prng, mrng }
    }
    fn step(&mut self, iterations: u64) {
        for _ in 0..iterations {
            self.learner.iterate(&mut self.env, &mut self.ro, &mut self.prng, &mut self.mrng).unwrap();
        }
    }
}

/// The statistics are part of the learner's bytes: a learner saved after 2 iterations and
/// loaded back continues to the bits of one that never stopped, and they moved (every
/// rollout step merges its observations, every rollout its returns).
#[test]
fn normalization_statistics_resume_exactly() {
    one_thread();
    let cfg = normalized(1);
    let mut whole = Run::new(&cfg, 21);
    whole.step(2);
    let saved = whole.learner.to_bytes().unwrap();
    let stats = whole.learner.norm_stats();
    let (obs, value) = (stats.obs.unwrap(), stats.value.unwrap());
    assert_eq!(obs.count, 2 * 25 * 32, "one row per world and rollout step");
    assert_eq!(value.count, 2 * 25 * 32, "one return per world-step and head");
    assert!(obs.m2.iter().any(|&x| x > 0.0) && value.m2.iter().all(|&x| x > 0.0));
    let mut cut = Run::new(&cfg, 21);
    cut.step(2);
    cut.learner = Mappo::from_bytes(&cfg, &saved, 3, chrono_env::obs_dim(3)).unwrap();
    assert_eq!(cut.learner.norm_stats(), whole.learner.norm_stats(), "restored statistics");
    whole.step(2);
    cut.step(2);
    assert_eq!(cut.learner.to_bytes().unwrap(), whole.learner.to_bytes().unwrap());
}

/// Evaluating or playing never moves the statistics: the evaluation returns are the same
/// twice and the learner's bytes are those before.
#[test]
fn normalization_statistics_are_frozen_at_evaluation() {
    one_thread();
    let mut run = Run::new(&normalized(1), 22);
    run.step(2);
    let before = run.learner.to_bytes().unwrap();
    let first = eval(&run.learner);
    let second = eval(&run.learner);
    assert_eq!(first.to_bits(), second.to_bits());
    assert_eq!(run.learner.to_bytes().unwrap(), before);
}

/// The normalizations keep the thread-count contract: the same bits for any `mappo.threads`.
#[test]
fn normalized_updates_give_the_same_bits_on_any_thread_count() {
    one_thread();
    let mut one = Run::new(&normalized(1), 23);
    one.step(3);
    for threads in [2, 0] {
        let mut many = Run::new(&normalized(threads), 23);
        many.step(3);
        assert_eq!(many.learner.to_bytes().unwrap(), one.learner.to_bytes().unwrap(), "{threads} threads");
    }
}

/// A learner saved without statistics (every learner before they existed) loads and plays
/// under a config without the keys, and is refused, naming the key, by one that asks for
/// them; a normalized learner is refused by a config that leaves its key off.
#[test]
fn statistics_must_match_the_config_they_are_loaded_with() {
    one_thread();
    let plain_cfg = MappoConfig { envs: 32, hidden: 16, epochs: 2, minibatches: 2, ..Default::default() };
    let mut plain = Run::new(&plain_cfg, 24);
    plain.step(1);
    let bytes = plain.learner.to_bytes().unwrap();
    let d = chrono_env::obs_dim(3);
    let back = Mappo::from_bytes(&plain_cfg, &bytes, 3, d).unwrap();
    assert_eq!(eval(&back).to_bits(), eval(&plain.learner).to_bits());
    let play = chrono_mappo::state::playing_config(&bytes).unwrap();
    assert_eq!(play, MappoConfig { hidden: 16, ..Default::default() });
    for (cfg, key) in [
        (MappoConfig { obs_norm: true, ..plain_cfg.clone() }, "mappo.obs-norm"),
        (MappoConfig { value_norm: ValueNorm::Running, ..plain_cfg.clone() }, "mappo.value-norm"),
    ] {
        let e = Mappo::from_bytes(&cfg, &bytes, 3, d).unwrap_err().to_string();
        assert!(e.contains("has no") && e.contains(key), "{e}");
    }
    let mut norm = Run::new(&normalized(1), 24);
    norm.step(1);
    let nbytes = norm.learner.to_bytes().unwrap();
    let e =
        Mappo::from_bytes(&MappoConfig { obs_norm: false, ..normalized(1) }, &nbytes, 3, d).unwrap_err().to_string();
    assert!(e.contains("trained with mappo.obs-norm"), "{e}");
    // Played without its run's config, a normalized learner's actor acts as its own does.
    let play = chrono_mappo::state::playing_config(&nbytes).unwrap();
    assert!(play.obs_norm && play.value_norm != ValueNorm::Off && play.obs_clip == 10.0, "{play:?}");
    let played = Mappo::from_bytes(&play, &nbytes, 3, d).unwrap();
    assert_eq!(eval(&played).to_bits(), eval(&norm.learner).to_bits());
}
