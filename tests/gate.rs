//! Evaluation-gated fine-tuning (chrono_meta::gate): the schedule of comparison episodes, a
//! worse candidate sent back to the incumbent bit for bit, a better one kept, and the budget
//! and replay buffer counting the comparison episodes.
use chrono_env::{EnvConfig, Flow, Rollout, Task};
use chrono_maddpg::{ActorPrior, MaddpgConfig};
use chrono_meta::{
    finetune, stream, EvalConfig, EvalRow, FinetuneConfig, GateConfig, GateState, Learner, Schedule, Stream,
    TrainState, Units,
};

struct Rows(Vec<(u64, u64)>);
impl Units<TrainState> for Rows {
    fn row(&mut self, r: &EvalRow) -> chrono_meta::Result<Flow> {
        self.0.push((r.episodes, r.env_steps));
        Ok(Flow::Continue)
    }
}

fn learner(seed: u64) -> (Learner, chrono_env::Env) {
    // The scripted prior with a zero output layer: the actors start as a good controller, so a
    // large output bias makes a clearly worse one.
    let env = EnvConfig {
        scenario: chrono_env::ScenarioParams {
            context: chrono_env::OrderContext::Inferred,
            beta: 3.0,
            ..Default::default()
        },
        ..Default::default()
    }
    .init(Task::from_index(3, 4).unwrap())
    .unwrap();
    let cfg = MaddpgConfig {
        hidden: 8,
        batch_size: 16,
        actor_prior: ActorPrior::Scripted,
        actor_output_init: chrono_maddpg::ActorOutputInit::Zero,
        ..Default::default()
    };
    let maddpg = cfg.init(3, env.obs_dim(), &mut stream(seed, Stream::Init, 0)).unwrap();
    (Learner::new(maddpg, Schedule { warmup: 30, update_every: 3, ..Schedule::default() }).unwrap(), env)
}

/// Push every agent's action towards +x: the output layer's x bias set to `b`.
fn spoil(l: &mut Learner, b: f32) {
    let s = l.maddpg.layout().specs.iter().find(|s| s.name == "actor.fc3.bias").unwrap().clone();
    for i in 0..3 {
        l.maddpg.params_mut()[s.offset + 2 * i] = b;
    }
    let mut p = l.maddpg.actor_snapshot();
    p.set_noise_std(l.policy.noise_std());
    l.policy = p;
}

fn actors(l: &Learner) -> Vec<f32> {
    l.maddpg.params()[..l.maddpg.layout().actor_len].to_vec()
}

fn gate_once(candidate_bias: f32, incumbent_bias: f32) -> (Learner, GateState, Vec<f32>, Vec<f32>) {
    let (mut l, mut env) = learner(1);
    spoil(&mut l, incumbent_bias);
    let mut g = GateState::new(&l);
    let inc = actors(&l);
    spoil(&mut l, candidate_bias);
    let cand = actors(&l);
    let cfg = GateConfig { every: 4, episodes: 3 };
    let mut rollout = Rollout::new(&env);
    let run_stream = stream(9, Stream::EnvReset, 0);
    for k in 0..6 {
        assert!(g.due(&cfg, 4 + k, 100), "inside the gate at {k}");
        g.step(&cfg, &mut l, &mut env, &mut rollout, &run_stream).unwrap();
    }
    (l, g, inc, cand)
}

#[test]
fn a_worse_candidate_goes_back_to_the_incumbent_and_a_better_one_stays() {
    let (l, g, inc, cand) = gate_once(4.0, 0.0);
    assert_ne!(inc, cand);
    assert_eq!(actors(&l), inc, "rejected: the incumbent's actors, bit for bit");
    assert_eq!((g.progress.gates, g.progress.accepted, g.progress.played, g.progress.phase), (1, 0, 6, 0));
    // The comparison episodes are experience and budget: 6 episodes of 25 steps, no update.
    assert_eq!((l.episodes, l.env_steps, l.replay.len(), l.maddpg.updates()), (6, 150, 150, 0));
    let mut snap = l.greedy_policy();
    let mut want = l.maddpg.actor_snapshot();
    let obs = vec![0.1f32; 3 * l.maddpg.obs_dim()];
    let (mut a, mut b) = (vec![0.0; 6], vec![0.0; 6]);
    snap.act_deterministic(&obs, &mut a).unwrap();
    want.act_deterministic(&obs, &mut b).unwrap();
    assert_eq!(a, b, "the acting snapshot was rebuilt from the restored actors");

    let (l, g, inc, cand) = gate_once(0.0, 4.0);
    assert_ne!(inc, cand);
    assert_eq!(actors(&l), cand, "accepted: the candidate stays");
    assert_eq!(&g.incumbent.params()[..cand.len()], &cand[..], "and becomes the incumbent");
    assert_eq!((g.progress.gates, g.progress.accepted), (1, 1));
}

#[test]
fn the_gate_runs_every_k_training_episodes_and_fits_the_budget() {
    let (l, _) = learner(1);
    let cfg = GateConfig { every: 3, episodes: 2 };
    let mut g = GateState::new(&l);
    // 15 episodes: T T T G G G G T T T G G G G T (a gate needs its 4 episodes inside the budget).
    let mut plan = String::new();
    for done in 0..15 {
        if g.due(&cfg, done, 15) {
            plan.push('G');
            let p = &mut g.progress;
            p.played += 1;
            p.phase = (p.phase + 1) % cfg.episodes_per_gate();
            if p.phase == 0 {
                p.gates += 1;
            }
        } else {
            plan.push('T');
        }
    }
    assert_eq!(plan, "TTTGGGGTTTGGGGT");
    assert!(!g.due(&GateConfig { every: 0, episodes: 2 }, 3, 15), "every = 0: never");
}

#[test]
fn gated_fine_tuning_counts_its_comparison_episodes_in_the_budget_and_differs() {
    let run = |gate_every: u64| {
        let (l, mut env) = learner(2);
        let ft =
            FinetuneConfig { episodes: 12, eval_every: 2, gate_every, gate_episodes: 1, ..FinetuneConfig::paper() };
        let mut rows = Rows(Vec::new());
        let (l, _) = finetune(
            l.maddpg,
            &Schedule { warmup: 30, update_every: 3, ..Schedule::default() },
            &mut env,
            Task::from_index(3, 4).unwrap(),
            &ft,
            &EvalConfig { episodes: 2, ..Default::default() },
            5,
            &mut rows,
        )
        .unwrap();
        (rows.0, l.maddpg.updates(), actors(&l))
    };
    let (plain_rows, plain_updates, plain) = run(0);
    let (rows, updates, gated) = run(4);
    assert_eq!(rows, plain_rows, "the same rows: episodes and env steps include the gate's");
    assert_eq!(rows.last(), Some(&(12, 300)));
    assert!(updates < plain_updates, "no updates during comparison episodes: {updates} vs {plain_updates}");
    assert_ne!(gated, plain);
    let bad = FinetuneConfig { gate_every: 4, gate_episodes: 0, ..Default::default() }.validate().unwrap_err();
    assert!(bad.to_string().starts_with("finetune.gate-episodes = 0"), "{bad}");
}
