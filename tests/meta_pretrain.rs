//! Pre-training contracts: META's result does not depend on how many threads run its inner loops,
//! the same seed gives the same bits, and META and DR do differ.
use chrono_env::{EnvConfig, Flow, Task};
use chrono_maddpg::MaddpgConfig;
use chrono_meta::{
    pretrain, stream, EvalConfig, EvalRow, Learner, Method, PretrainConfig, Schedule, Stream, TrainState, Units,
};

struct Rows(Vec<(u64, u64, u64, u64)>);
impl Units<TrainState> for Rows {
    fn row(&mut self, r: &EvalRow) -> chrono_meta::Result<Flow> {
        self.0.push((r.episodes, r.env_steps, r.updates, r.eval.mean.to_bits()));
        Ok(Flow::Continue)
    }
}

/// A run's final parameters and its curve rows (episodes, env steps, updates, the mean's bits).
type Trained = (Vec<f32>, Vec<(u64, u64, u64, u64)>);

fn run(method: Method, threads: usize, seed: u64) -> Trained {
    run_k(method, threads, seed, 1)
}

fn run_k(method: Method, threads: usize, seed: u64, inner: u64) -> Trained {
    let cfg = MaddpgConfig { hidden: 8, batch_size: 16, ..Default::default() };
    let env = EnvConfig::default().init(Task::from_index(3, 0).unwrap()).unwrap();
    let maddpg = cfg.init(3, env.obs_dim(), &mut stream(seed, Stream::Init, 0)).unwrap();
    let learner =
        Learner::new(maddpg, Schedule { warmup: 30, update_every: 3, updates: 2, ..Schedule::default() }).unwrap();
    let tasks: Vec<Task> = (0..4).map(|t| Task::from_index(3, t).unwrap()).collect();
    let pc = PretrainConfig { epochs: 8, eval_every: 4, threads, inner_episodes: inner, ..Default::default() };
    let mut rows = Rows(Vec::new());
    let p = pretrain(
        method,
        learner,
        &env,
        &tasks,
        &pc,
        &EvalConfig { episodes: 3, ..Default::default() },
        seed,
        &mut rows,
    )
    .unwrap();
    let mut w = p.maddpg.params().to_vec();
    w.extend_from_slice(p.maddpg.target_params());
    (w, rows.0)
}

#[test]
fn meta_is_the_same_on_one_thread_and_on_many() {
    let one = run(Method::Meta, 1, 3);
    assert_eq!(one, run(Method::Meta, 2, 3));
    assert_eq!(one, run(Method::Meta, 0, 3));
    assert_eq!(one.1.len(), 3, "rows at epochs 0, 4, 8");
    assert_eq!(one.1[2].1, 8 * 3 * 25, "env steps of 8 epochs x 3 tasks");
    assert!(one.1[2].2 > 0, "inner loops updated");
}

#[test]
fn longer_inner_loops_see_k_episodes_per_task_for_meta_and_dr_alike() {
    let meta = run_k(Method::Meta, 2, 3, 3);
    assert_eq!(meta, run_k(Method::Meta, 1, 3, 3), "thread count still does not matter");
    assert_eq!(meta.1[2].1, 8 * 3 * 3 * 25, "8 epochs x 3 tasks x 3 episodes x 25 steps");
    let dr = run_k(Method::Dr, 1, 3, 3);
    assert_eq!(dr.1[2].1, meta.1[2].1, "DR gets the same env steps");
    assert!(meta.1[2].2 > run(Method::Meta, 1, 3).1[2].2, "more updates per inner loop");
    assert_ne!(meta.0, run(Method::Meta, 1, 3).0);
    let e = PretrainConfig { inner_episodes: 0, ..Default::default() }.validate(4).unwrap_err().to_string();
    assert!(e.contains("pretrain.inner-episodes"), "{e}");
}

#[test]
fn same_seed_same_bits_and_meta_differs_from_dr() {
    let dr = run(Method::Dr, 1, 4);
    assert_eq!(dr, run(Method::Dr, 1, 4));
    assert_ne!(dr.0, run(Method::Dr, 1, 5).0);
    let meta = run(Method::Meta, 1, 4);
    assert_ne!(dr.0, meta.0, "META and DR must not end at the same weights");
    assert_eq!(dr.1[2].1, meta.1[2].1, "same env steps");
}

#[test]
fn tasks_per_epoch_is_checked_against_the_split() {
    let e = PretrainConfig { tasks_per_epoch: 5, ..Default::default() }.validate(4).unwrap_err().to_string();
    assert_eq!(e, "pretrain.tasks-per-epoch = 5: must be between 1 and 4 (the number of training tasks)");
    assert!(PretrainConfig { tasks_per_epoch: 0, ..Default::default() }.validate(4).is_err());
}
