//! The env contract: determinism, reset invariants, observation length, truncation, finiteness.
use chrono_env::{obs_dim, BatchEnv, EnvConfig, Policy, RandomPolicy, Rollout, ScenarioParams, Task};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn env(n: usize, task: usize, beta: f64) -> chrono_env::Env {
    let cfg = EnvConfig { scenario: ScenarioParams { n_agents: n, beta, ..Default::default() }, ..Default::default() };
    cfg.init(Task::from_index(n, task).unwrap()).unwrap()
}

/// Every position, velocity, action and reward of `episodes` random episodes, as bits.
fn trace(seed: u64, episodes: usize) -> Vec<u64> {
    let mut e = env(3, 4, 1.0);
    let mut ro = Rollout::new(&e);
    let (mut er, mut pr) = (ChaCha8Rng::seed_from_u64(seed), ChaCha8Rng::seed_from_u64(seed + 1));
    struct Rec(Vec<u64>);
    impl<P> chrono_env::Observer<P> for Rec {
        fn on_step(&mut self, t: &chrono_env::Transition<'_>, _: &mut P) -> chrono_env::Flow {
            let s = t.state;
            for i in 0..s.n {
                self.0.extend([s.px[i], s.py[i], s.vx[i], s.vy[i], t.rewards[i]].map(f64::to_bits));
            }
            self.0.extend(t.actions.iter().map(|a| a.to_bits()));
            self.0.extend(t.next_obs.iter().map(|o| o.to_bits() as u64));
            chrono_env::Flow::Continue
        }
    }
    let mut rec = Rec(Vec::new());
    for _ in 0..episodes {
        ro.episode(&mut e, &mut RandomPolicy, &mut rec, &mut er, &mut pr);
    }
    rec.0
}

#[test]
fn same_seed_same_bits_different_seed_different_bits() {
    let a = trace(7, 4);
    assert_eq!(a, trace(7, 4));
    assert_ne!(a, trace(8, 4));
}

#[test]
fn observation_length_and_truncation() {
    for n in 2..=8 {
        let mut e = env(n, 0, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
        e.reset(&mut rng);
        assert_eq!(e.obs().len(), n * obs_dim(n), "n={n}");
        assert_eq!(obs_dim(3), 17);
        let actions = vec![0.3f32; 2 * n];
        for t in 1..=25 {
            let done = e.step(&actions);
            assert_eq!(done, t == 25, "n={n} step {t}");
            assert!(e.rewards().iter().all(|r| r.is_finite()));
        }
        let stats =
            Rollout::new(&e).episode(&mut e, &mut RandomPolicy, &mut (), &mut rng, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(stats.steps, 25);
        let per_agent: f64 = stats.agent_returns[..n].iter().sum();
        assert!((per_agent - stats.team_return).abs() < 1e-9);
    }
}

#[test]
fn reset_invariants() {
    for n in 2..=8 {
        for sep in [0.3, 0.5] {
            let cfg = EnvConfig {
                scenario: ScenarioParams { n_agents: n, min_landmark_separation: sep, ..Default::default() },
                ..Default::default()
            };
            let mut e = cfg.init(Task::from_index(n, 0).unwrap()).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            for ep in 0..200 {
                e.reset(&mut rng);
                let s = e.state();
                for i in 0..n {
                    for v in [s.px[i], s.py[i], s.lx[i], s.ly[i]] {
                        assert!((-1.0..1.0).contains(&v), "n={n} ep {ep}: {v} outside the arena");
                    }
                    assert_eq!((s.vx[i], s.vy[i]), (0.0, 0.0));
                    for j in (i + 1)..n {
                        let d = ((s.lx[i] - s.lx[j]).powi(2) + (s.ly[i] - s.ly[j]).powi(2)).sqrt();
                        assert!(d >= sep, "n={n} ep {ep}: landmarks {i},{j} {d} < {sep}");
                    }
                }
            }
        }
    }
}

#[test]
fn bad_scenarios_are_rejected_with_the_parameter_named() {
    let bad =
        |sp: ScenarioParams| EnvConfig { scenario: sp, ..Default::default() }.init(Task::from_index(3, 0).unwrap());
    let e = bad(ScenarioParams { beta: -1.0, ..Default::default() }).unwrap_err().to_string();
    assert!(e.starts_with("beta = -1"), "{e}");
    let e = bad(ScenarioParams { min_landmark_separation: 0.2, ..Default::default() }).unwrap_err().to_string();
    assert!(e.starts_with("min-landmark-separation = 0.2"), "{e}");
    let e = bad(ScenarioParams { n_agents: 4, ..Default::default() }).unwrap_err().to_string();
    assert!(e.contains("must order exactly 4 agents"), "{e}");
}

#[test]
fn batched_step_equals_single_step_env_by_env() {
    for n in [2, 3, 5] {
        let n_envs = 37;
        let cfg = EnvConfig {
            scenario: ScenarioParams { n_agents: n, beta: 1.5, ..Default::default() },
            ..Default::default()
        };
        let task = Task::from_index(n, 1).unwrap();
        let mut batch = BatchEnv::new(&cfg, task, n_envs, 99).unwrap();
        let mut singles: Vec<_> = (0..n_envs).map(|_| cfg.init(task).unwrap()).collect();
        let mut rngs: Vec<_> = (0..n_envs).map(|e| BatchEnv::env_rng(99, e)).collect();
        for (s, r) in singles.iter_mut().zip(rngs.iter_mut()) {
            s.reset(r);
        }
        batch.reset_all();
        let mut arng = ChaCha8Rng::seed_from_u64(5);
        let mut actions = vec![0f32; n_envs * 2 * n];
        let mut one = vec![0f32; n * obs_dim(n)];
        for step in 0..60 {
            RandomPolicy.act(&[], &mut actions, &mut arng);
            for a in actions.iter_mut().step_by(3) {
                *a *= 1.7; // some actions out of range, to exercise clipping
            }
            // The batch takes actions feature-major: component c of agent i of world e at
            // [(2i + c) * n_envs + e].
            let mut fm = vec![0f32; actions.len()];
            for e in 0..n_envs {
                for c in 0..2 * n {
                    fm[c * n_envs + e] = actions[e * 2 * n + c];
                }
            }
            batch.step(&fm);
            for (e, s) in singles.iter_mut().enumerate() {
                let done = s.step(&actions[e * 2 * n..(e + 1) * 2 * n]);
                let br: Vec<f64> = (0..n).map(|i| batch.rewards()[i * n_envs + e]).collect();
                assert_eq!(br, s.rewards(), "n={n} step {step} env {e}: rewards");
                if done {
                    s.reset(&mut rngs[e]);
                }
                batch.obs_env(e, &mut one);
                assert_eq!(one, s.obs(), "n={n} step {step} env {e}: obs");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    /// Any bounded (or unbounded, it is clipped) action sequence keeps the state finite.
    #[test]
    fn finite_state_for_any_actions(seed in 0u64..1000, n in 2usize..=8, acts in prop::collection::vec(-1e6f32..1e6f32, 16)) {
        let mut e = env(n, 0, 3.0);
        e.reset(&mut ChaCha8Rng::seed_from_u64(seed));
        for t in 0..25 {
            let a: Vec<f32> = (0..2 * n).map(|k| acts[(k + t) % acts.len()]).collect();
            e.step(&a);
            prop_assert!(e.state().is_finite());
            prop_assert!(e.obs().iter().all(|o| o.is_finite()));
            prop_assert!(e.rewards().iter().all(|r| r.is_finite()));
        }
    }
}
