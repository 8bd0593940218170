//! Tests of the learner against a naive f64 reference written from the equations.

use super::*;
use crate::noise::NoiseConfig;
use crate::prior::ActorPrior;
use rand::{Rng, SeedableRng};

const N: usize = 2;
const D: usize = 3;
const H: usize = 6;

fn cfg() -> MaddpgConfig {
    MaddpgConfig { hidden: H, action_reg: 0.1, noise: NoiseConfig::default(), ..Default::default() }
}

fn learner(seed: u64) -> Maddpg {
    cfg().init(N, D, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

fn random_batch(n: usize, d: usize, b: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
    Batch::from_rows(n, d, &u(b * n * d), &u(b * n * 2), &u(b * n), &u(b * n * d)).unwrap()
}

// ---------- naive f64 reference ----------

fn seg<'a>(l: &ParamLayout, p: &'a [f64], spec: usize, agent: usize) -> &'a [f64] {
    let s = &l.specs[spec];
    &p[s.offset + agent * s.per_agent..s.offset + (agent + 1) * s.per_agent]
}

/// relu(relu(x W1 + b1) W2 + b2) W3 + b3 for agent `i` of the net starting at spec `first`.
fn mlp(l: &ParamLayout, p: &[f64], first: usize, i: usize, x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    for layer in 0..3 {
        let b = seg(l, p, first + 2 * layer, i);
        let w = seg(l, p, first + 2 * layer + 1, i);
        let out = b.len();
        let mut y = b.to_vec();
        for (k, xk) in h.iter().enumerate() {
            for j in 0..out {
                y[j] += xk * w[k * out + j];
            }
        }
        if layer < 2 {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        h = y;
    }
    h
}

fn obs_of(b: &Batch, i: usize, k: usize) -> Vec<f64> {
    let d = b.obs_dim();
    let r = (i * b.len() + k) * d;
    b.obs[r..r + d].iter().map(|&v| v as f64).collect()
}
fn next_obs_of(b: &Batch, i: usize, k: usize) -> Vec<f64> {
    let d = b.obs_dim();
    let r = (i * b.len() + k) * d;
    b.next_obs[r..r + d].iter().map(|&v| v as f64).collect()
}
fn act_of(b: &Batch, i: usize, k: usize) -> Vec<f64> {
    let r = (i * b.len() + k) * 2;
    b.act[r..r + 2].iter().map(|&v| v as f64).collect()
}

/// Joint critic input: all observations in agent order, then all actions in agent order.
fn joint(obs: &[Vec<f64>], act: &[Vec<f64>]) -> Vec<f64> {
    obs.iter().flatten().chain(act.iter().flatten()).copied().collect()
}

/// Agent `i`'s action from the equations: `tanh(MLP_i(o) + prior_i(o))`, the `pd` prior being
/// `8 r - 1 v` with `r` the own landmark (observation floats 4 + 2i, 5 + 2i) and `v` the
/// velocity (floats 0, 1); the regulariser sees the MLP's output only.
/// The `scripted` prior is `8 (r - w r / |r|) - v` (`w` the context's wait distance, float
/// `obs_dim(N)`, and nothing while `|r| <= w`) plus `4 (0.36 - |q|) / 0.36` along `-q / |q|` for
/// each other agent at `q` (floats `4 + 2N ..`) closer than 0.36 m.
fn ref_act(l: &ParamLayout, p: &[f64], i: usize, obs: &[f64]) -> Vec<f64> {
    let pre = mlp(l, p, 0, i, obs);
    let n = l.n_agents;
    let scripted = |c: usize| {
        let r = [obs[4 + 2 * i], obs[5 + 2 * i]];
        let (dist, wait) = (r[0].hypot(r[1]), obs[chrono_env::obs_dim(n)]);
        let travel = if dist > wait { r[c] * (dist - wait) / dist } else { 0.0 };
        let mut a = 8.0 * travel - obs[c];
        for j in 0..n - 1 {
            let q = [obs[4 + 2 * n + 2 * j], obs[5 + 2 * n + 2 * j]];
            let d = q[0].hypot(q[1]);
            if d < 0.36 && d > 0.0 {
                a -= q[c] / d * 4.0 * (0.36 - d) / 0.36;
            }
        }
        a
    };
    let prior = |c: usize| match l.actor_prior {
        crate::prior::ActorPrior::None => 0.0,
        crate::prior::ActorPrior::Pd => 8.0 * obs[4 + 2 * i + c] - obs[c],
        crate::prior::ActorPrior::Scripted => scripted(c),
        crate::prior::ActorPrior::ScriptedExact => scripted(c).clamp(-0.999, 0.999).atanh(),
    };
    pre.iter().enumerate().map(|(c, v)| (v + prior(c)).tanh()).collect()
}

fn ref_critic_loss(l: &ParamLayout, online: &[f64], target: &[f64], b: &Batch, gamma: f64, i: usize) -> f64 {
    ref_td_loss(l, online, target, b, gamma, i, i, &[i])
}

/// Loss of the online critic in stack slice `critic` against agent `i`'s TD target
/// `r_i + gamma min_{t in targets} Q'_t(x', mu'(o'))`, from the equations (one target slice:
/// MADDPG's `Q'_i`; two: the clipped double-Q target).
#[allow(clippy::too_many_arguments)]
fn ref_td_loss(
    l: &ParamLayout,
    online: &[f64],
    target: &[f64],
    b: &Batch,
    gamma: f64,
    i: usize,
    critic: usize,
    targets: &[usize],
) -> f64 {
    let n = l.n_agents;
    let mut total = 0.0;
    for k in 0..b.len() {
        let nobs: Vec<Vec<f64>> = (0..n).map(|j| next_obs_of(b, j, k)).collect();
        let nact: Vec<Vec<f64>> = (0..n).map(|j| ref_act(l, target, j, &nobs[j])).collect();
        let xn = joint(&nobs, &nact);
        let q_next = targets.iter().map(|&t| mlp(l, target, ix::CRITIC, t, &xn)[0]).fold(f64::INFINITY, f64::min);
        let y = b.rew[i * b.len() + k] as f64 + gamma * q_next;
        let obs: Vec<Vec<f64>> = (0..n).map(|j| obs_of(b, j, k)).collect();
        let act: Vec<Vec<f64>> = (0..n).map(|j| act_of(b, j, k)).collect();
        let q = mlp(l, online, ix::CRITIC, critic, &joint(&obs, &act))[0];
        total += (q - y) * (q - y);
    }
    total / b.len() as f64
}

fn ref_actor_loss(l: &ParamLayout, online: &[f64], b: &Batch, reg: f64, i: usize) -> f64 {
    let n = l.n_agents;
    let (mut q, mut p2) = (0.0, 0.0);
    for k in 0..b.len() {
        let obs: Vec<Vec<f64>> = (0..n).map(|j| obs_of(b, j, k)).collect();
        let mut act: Vec<Vec<f64>> = (0..n).map(|j| act_of(b, j, k)).collect();
        let pre = mlp(l, online, 0, i, &obs[i]);
        p2 += pre.iter().map(|v| v * v).sum::<f64>();
        act[i] = ref_act(l, online, i, &obs[i]);
        q += mlp(l, online, ix::CRITIC, i, &joint(&obs, &act))[0];
    }
    -q / b.len() as f64 + reg * p2 / (2 * b.len()) as f64
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn assert_close(got: f64, want: f64, atol: f64, rtol: f64, what: &str) {
    assert!((got - want).abs() <= atol + rtol * want.abs(), "{what}: got {got}, want {want}");
}

// ---------- tests ----------

#[test]
fn shapes_and_names_are_sorted() {
    let m = learner(0);
    let np = m.named_params().unwrap();
    let names: Vec<&str> = np.iter().map(|(n, _)| n.as_str()).collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    let c = N * D + N * 2;
    let shape = |name: &str| np.iter().find(|(n, _)| n == name).unwrap().1.dims().to_vec();
    assert_eq!(shape("actor.fc1.weight"), vec![N, D, H]);
    assert_eq!(shape("actor.fc3.weight"), vec![N, H, 2]);
    assert_eq!(shape("actor.fc3.bias"), vec![N, 2]);
    assert_eq!(shape("critic.fc1.weight"), vec![N, c, H]);
    assert_eq!(shape("critic.fc3.weight"), vec![N, H, 1]);
    assert_eq!(m.params().len(), m.layout().total_len);
    assert_eq!(m.params(), m.target_params(), "targets start as copies");
}

#[test]
fn critic_input_is_all_obs_then_all_actions_in_agent_order() {
    let mut m = learner(1);
    let b = random_batch(N, D, 7, 2);
    let c = N * D + N * 2;
    // For each probe column, make critic 0 the identity on that input column:
    // h1_0 = x[col] + 10 (> 0), h2_0 = h1_0, Q = h2_0 - 10.
    for col in [0, D + 1, N * D, N * D + 2 + 1] {
        let l = m.layout().clone();
        let mut p = m.params().to_vec();
        for spec in ix::CRITIC..l.specs.len() {
            let s = &l.specs[spec];
            p[s.offset..s.offset + s.per_agent].fill(0.0);
        }
        let o = |i: usize| l.specs[i].offset;
        p[o(ix::C_W1) + col * H] = 1.0;
        p[o(ix::C_B1)] = 10.0;
        p[o(ix::C_W2)] = 1.0;
        p[o(ix::C_W3)] = 1.0;
        p[o(ix::C_B3)] = -10.0;
        m.set_params(&p).unwrap();
        let q = m.q_values(&b).unwrap();
        for (k, &qk) in q.iter().enumerate().take(b.len()) {
            let want = if col < N * D {
                b.obs[((col / D) * b.len() + k) * D + col % D]
            } else {
                let a = col - N * D;
                b.act[((a / 2) * b.len() + k) * 2 + a % 2]
            };
            assert!((qk - want).abs() < 1e-5, "col {col} row {k}: {qk} vs {want}");
            assert_eq!(b.x[k * c + col], want);
        }
    }
}

#[test]
fn losses_match_the_reference() {
    let mut m = learner(3);
    let b = random_batch(N, D, 9, 4);
    let before_online = f64s(m.params());
    let before_target = f64s(m.target_params());
    let stats = m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let gamma = m.config().gamma;
    for i in 0..N {
        let want = ref_critic_loss(m.layout(), &before_online, &before_target, &b, gamma, i);
        assert_close(stats.critic_loss[i] as f64, want, 1e-5, 1e-4, "critic loss");
    }
    assert_actor_loss_matches(&m, &before_online, &stats, &b);
}

/// The actor loss of `stats` is the reference's, evaluated with the critics after their step
/// (`m`'s) and the actors before theirs (`before_online`'s).
fn assert_actor_loss_matches(m: &Maddpg, before_online: &[f64], stats: &UpdateStats, b: &Batch) {
    let mut mixed = before_online.to_vec();
    let al = m.layout().actor_len;
    mixed[al..].copy_from_slice(&f64s(&m.params()[al..]));
    for i in 0..N {
        let want = ref_actor_loss(m.layout(), &mixed, b, 0.1, i);
        assert_close(stats.actor_loss.as_ref().unwrap()[i] as f64, want, 1e-5, 1e-4, "actor loss");
    }
}

#[test]
fn gradients_match_finite_differences() {
    check_gradients(5, 1);
}

#[test]
fn chunked_gradients_match_finite_differences_past_chunk_boundaries() {
    // 2 full chunks and a partial one.
    check_gradients(2 * CHUNK_ROWS + 7, 5);
}

/// Analytic gradients of both losses at batch size `bs` against central differences of the
/// f64 reference, for every `stride`-th parameter.
fn check_gradients(bs: usize, stride: usize) {
    let m = learner(5);
    let b = random_batch(N, D, bs, 6);
    let (l, target, gamma) = (m.layout().clone(), f64s(m.target_params()), m.config().gamma);
    let critic_total = |p: &[f64]| (0..N).map(|i| ref_critic_loss(&l, p, &target, &b, gamma, i)).sum::<f64>();
    assert_gradients_match(m, &b, &critic_total, stride);
}

/// `m`'s analytic gradients on `b` against central differences of `critic_total` (critic
/// tensors) and of the reference actor loss (actor tensors), every `stride`-th parameter.
fn assert_gradients_match(mut m: Maddpg, b: &Batch, critic_total: &dyn Fn(&[f64]) -> f64, stride: usize) {
    let l = m.layout().clone();
    let online = f64s(m.params());
    m.critic_grads(b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    m.actor_grads(b).unwrap();
    let h = 1e-6;
    let actor_total = |p: &[f64]| (0..N).map(|i| ref_actor_loss(&l, p, b, 0.1, i)).sum::<f64>();
    let mut checked = 0;
    for (si, s) in l.specs.iter().enumerate() {
        for j in (s.offset..s.offset + s.len).step_by(stride) {
            let f: &dyn Fn(&[f64]) -> f64 = if si >= ix::CRITIC { critic_total } else { &actor_total };
            let (mut pp, mut pm) = (online.clone(), online.clone());
            pp[j] += h;
            pm[j] -= h;
            let fd = (f(&pp) - f(&pm)) / (2.0 * h);
            assert_close(m.grads[j] as f64, fd, 2e-5, 1e-3, &format!("d loss / d {}[{}]", s.name, j - s.offset));
            checked += 1;
        }
    }
    assert!(checked >= l.total_len / stride);
}

#[test]
fn a_critic_step_reduces_the_critic_loss_on_a_fixed_batch() {
    let mut m = learner(7);
    let b = random_batch(N, D, 32, 8);
    let target = f64s(m.target_params());
    let gamma = m.config().gamma;
    let before = m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap().critic_loss;
    let after = f64s(m.params());
    for (i, &l_before) in before.iter().enumerate() {
        let l_after = ref_critic_loss(m.layout(), &after, &target, &b, gamma, i);
        assert!(l_after < l_before as f64, "agent {i}: {l_after} !< {l_before}");
    }
}

#[test]
fn soft_update_is_eq_10() {
    let mut t = vec![1.0f32, -2.0, 0.5];
    soft_update(&mut t, &[3.0, 2.0, 0.5], 0.25);
    assert_eq!(t, vec![1.5, -1.0, 0.5]);
    let mut m = learner(9);
    let b = random_batch(N, D, 8, 10);
    let t0 = m.target_params().to_vec();
    m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let tau = m.config().tau as f32;
    for ((&t1, &t0), &s) in m.target_params().iter().zip(&t0).zip(m.params()) {
        assert_eq!(t1, t0 + tau * (s - t0));
    }
}

#[test]
fn same_seed_same_batches_same_bytes() {
    let run = || {
        let mut m = learner(11);
        let mut rb = crate::ReplayBuffer::new(N, D, 100).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..100 {
            let mut u = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
            let (o, a, r, no) = (u(N * D), u(N * 2), u(N), u(N * D));
            rb.push(&o, &a, &r, &no).unwrap();
        }
        let mut batch = Batch::new(N, D, 16);
        let mut stats = Vec::new();
        for _ in 0..20 {
            rb.sample_into(&mut batch, &mut rng).unwrap();
            stats.push(m.update(&batch, &mut ChaCha8Rng::seed_from_u64(0)).unwrap());
        }
        (m, stats)
    };
    let (a, sa) = run();
    let (b, sb) = run();
    assert_eq!(sa, sb);
    let bytes = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bytes(a.params()), bytes(b.params()));
    assert_eq!(bytes(a.target_params()), bytes(b.target_params()));
    assert_eq!(bytes(&a.adam().m), bytes(&b.adam().m));
    assert_eq!(bytes(&a.adam().v), bytes(&b.adam().v));
    assert_ne!(a.params(), learner(11).params(), "training changed the weights");
}

#[test]
fn clone_is_deep_and_learner_is_send() {
    fn assert_send_sync<T: Send + Sync + Clone>() {}
    assert_send_sync::<Maddpg>();
    let mut a = learner(13);
    let b = a.clone();
    a.update(&random_batch(N, D, 4, 14), &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_ne!(a.params(), b.params());
    assert_eq!(b.params(), learner(13).params());
}

#[test]
fn reptile_helpers() {
    let mut theta = learner(15);
    let phi = learner(16);
    let t0 = theta.params().to_vec();
    theta.lerp_params_towards(phi.params(), 0.5).unwrap();
    for ((&t, &t0), &p) in theta.params().iter().zip(&t0).zip(phi.params()) {
        assert_eq!(t, t0 + 0.5 * (p - t0));
    }
    assert!(theta.lerp_params_towards(&[0.0; 3], 0.5).is_err());
    theta.sync_targets();
    assert_eq!(theta.params(), theta.target_params());
    // Named round trip and typed errors.
    let np = phi.named_params().unwrap();
    theta.set_named_params(&np).unwrap();
    assert_eq!(theta.params(), phi.params());
    let mut bad = np.clone();
    bad[0].1 = Tensor::zeros((N + 1, H), candle_core::DType::F32, &Device::Cpu).unwrap();
    let err = theta.set_named_params(&bad).unwrap_err().to_string();
    assert!(err.starts_with("parameter actor.fc1.bias: shape [3, 6]"), "{err}");
}

#[test]
fn snapshot_equals_candle_forward() {
    snapshot_matches_candle(MaddpgConfig::default(), 17);
}

#[test]
fn snapshot_equals_candle_forward_with_the_pd_prior() {
    snapshot_matches_candle(MaddpgConfig { actor_prior: ActorPrior::Pd, ..Default::default() }, 17);
}

#[test]
fn snapshot_equals_candle_forward_with_the_scripted_prior_and_a_zero_output_layer() {
    for init in [ActorOutputInit::Uniform, ActorOutputInit::Zero] {
        // obs_dim(3) = 17 and the context's two floats.
        let cfg = MaddpgConfig { actor_prior: ActorPrior::Scripted, actor_output_init: init, ..Default::default() };
        snapshot_matches_candle(cfg, 19);
    }
}

/// 3 agents with `d` observation floats each.
fn snapshot_matches_candle(cfg: MaddpgConfig, d: usize) {
    let m = cfg.init(3, d, &mut ChaCha8Rng::seed_from_u64(17)).unwrap();
    let mut snap = m.actor_snapshot();
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut max_diff = 0f32;
    for _ in 0..50 {
        let obs: Vec<f32> = (0..3 * d).map(|_| rng.random_range(-3.0..3.0)).collect();
        let (mut a, mut b) = (vec![0.0; 6], vec![0.0; 6]);
        m.act_deterministic(&obs, &mut a).unwrap();
        snap.act_deterministic(&obs, &mut b).unwrap();
        for (x, y) in a.iter().zip(&b) {
            max_diff = max_diff.max((x - y).abs());
        }
        // Noisy acting: same stream, same result, through the Policy trait too.
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(1));
        m.act_with_noise(&obs, &mut a, 0.2, &mut r1).unwrap();
        snap.set_noise_std(0.2);
        chrono_env::Policy::act(&mut snap, &obs, &mut b, &mut r2);
        snap.set_noise_std(0.0);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5);
        }
    }
    assert!(max_diff < 1e-6, "snapshot vs candle: max |diff| = {max_diff}");
    assert!(snap.act_deterministic(&[0.0; 5], &mut [0.0; 6]).is_err());
}

#[test]
fn non_finite_reward_stops_the_update_naming_the_loss() {
    let mut m = learner(19);
    let mut b = random_batch(N, D, 4, 20);
    b.rew[N * 4 - 1] = f32::NAN;
    let err = m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap_err().to_string();
    assert_eq!(err, "non-finite critic loss at update 0 (agent 1)");
    assert!(m.update(&random_batch(3, D, 4, 0), &mut ChaCha8Rng::seed_from_u64(0)).is_err(), "wrong N is an error");
}

#[test]
fn a_frozen_actor_does_not_move_while_the_critic_learns() {
    let mut m = learner(3);
    let b = random_batch(m.n_agents(), m.obs_dim(), 32, 4);
    let actor_len = m.layout().actor_len;
    let before = m.params().to_vec();
    m.set_actor_frozen(true);
    m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_eq!(&m.params()[..actor_len], &before[..actor_len], "actor weights moved while frozen");
    assert_ne!(&m.params()[actor_len..], &before[actor_len..], "the critic did not learn");
    m.set_actor_frozen(false);
    m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_ne!(&m.params()[..actor_len], &before[..actor_len], "released, the actor learns again");
}

#[test]
fn lr_scale_zero_freezes_everything_and_one_is_the_configured_rate() {
    let b = random_batch(N, D, 32, 5);
    let mut m = learner(3);
    let before = m.params().to_vec();
    m.set_lr_scale(0.0);
    m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_eq!(m.params(), &before[..], "lr scale 0 moved the weights");
    // Scale 1 is bit for bit the unscaled learner; scale 0.5 is a different, smaller step.
    let (mut a, mut c, mut h) = (learner(3), learner(3), learner(3));
    c.set_lr_scale(1.0);
    h.set_lr_scale(0.5);
    a.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    c.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    h.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_eq!(a.params(), c.params());
    let step = |m: &Maddpg| m.params().iter().zip(&before).map(|(x, y)| (x - y).abs() as f64).sum::<f64>();
    assert!(step(&h) > 0.0 && step(&h) < step(&a), "half rate: {} vs {}", step(&h), step(&a));
}

// ---------- twin critics, target smoothing, policy delay (MATD3) ----------

fn twin_cfg() -> MaddpgConfig {
    MaddpgConfig { twin_critics: true, ..cfg() }
}

fn twin_learner(seed: u64) -> Maddpg {
    twin_cfg().init(N, D, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

/// Loss of critic `k` of agent `i` (stack slice `k * N + i`) against the clipped double-Q target
/// `r_i + gamma min(Q'_i, Q'_{N+i})`.
fn ref_twin_critic_loss(
    l: &ParamLayout,
    online: &[f64],
    target: &[f64],
    b: &Batch,
    gamma: f64,
    i: usize,
    k: usize,
) -> f64 {
    let n = l.n_agents;
    ref_td_loss(l, online, target, b, gamma, i, k * n + i, &[i, n + i])
}

#[test]
fn twin_critics_regress_onto_the_smaller_target_critic() {
    let mut m = twin_learner(21);
    // The two critics of an agent differ: they start from independent draws (targets = copies).
    let b = random_batch(N, D, 9, 22);
    let (online, target) = (f64s(m.params()), f64s(m.target_params()));
    assert_eq!(m.layout().specs[ix::C_W1].shape[0], 2 * N);
    let stats = m.update(&b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let gamma = m.config().gamma;
    for i in 0..N {
        let want =
            (0..2).map(|k| ref_twin_critic_loss(m.layout(), &online, &target, &b, gamma, i, k)).sum::<f64>() / 2.0;
        assert_close(stats.critic_loss[i] as f64, want, 1e-5, 1e-4, "twin critic loss");
        // A min over two different critics is not what either one alone gives.
        let one = ref_critic_loss(m.layout(), &online, &target, &b, gamma, i);
        assert!((want - one).abs() > 1e-6, "agent {i}: the min made no difference");
    }
    // The actors follow the first critic of each agent (the reference reads stack slice i).
    assert_actor_loss_matches(&m, &online, &stats, &b);
}

#[test]
fn twin_gradients_match_finite_differences() {
    let m = twin_learner(23);
    let b = random_batch(N, D, CHUNK_ROWS + 5, 24);
    let (l, target, gamma) = (m.layout().clone(), f64s(m.target_params()), m.config().gamma);
    // The gradient is that of the sum of all 2N critics' losses.
    let critic_total = |p: &[f64]| {
        (0..N)
            .flat_map(|i| (0..2).map(move |k| (i, k)))
            .map(|(i, k)| ref_twin_critic_loss(&l, p, &target, &b, gamma, i, k))
            .sum::<f64>()
    };
    assert_gradients_match(m, &b, &critic_total, 7);
}

#[test]
fn policy_delay_moves_actors_and_targets_on_every_dth_update_only() {
    let mut m = MaddpgConfig { policy_delay: 2, ..twin_cfg() }.init(N, D, &mut ChaCha8Rng::seed_from_u64(25)).unwrap();
    let b = random_batch(N, D, 8, 26);
    let al = m.layout().actor_len;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let a0 = m.params()[..al].to_vec();
    assert!(m.update(&b, &mut rng).unwrap().actor_loss.is_some(), "update 0 moves the actors");
    let (a1, c1, t1) = (m.params()[..al].to_vec(), m.params()[al..].to_vec(), m.target_params().to_vec());
    assert_ne!(a0, a1);
    let s = m.update(&b, &mut rng).unwrap();
    assert!(s.actor_loss.is_none(), "update 1 is critic-only");
    assert_eq!(m.params()[..al], a1[..], "actors unchanged");
    assert_eq!(m.target_params(), &t1[..], "targets unchanged");
    assert_ne!(m.params()[al..], c1[..], "critics moved");
    assert!(m.update(&b, &mut rng).unwrap().actor_loss.is_some(), "update 2 moves the actors again");
    assert_ne!(m.params()[..al], a1[..]);
}

#[test]
fn target_smoothing_is_clipped_seeded_and_off_by_default() {
    let b = random_batch(N, D, 16, 28);
    let loss = |cfg: MaddpgConfig, seed: u64| {
        let mut m = cfg.init(N, D, &mut ChaCha8Rng::seed_from_u64(27)).unwrap();
        m.update(&b, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap().critic_loss
    };
    let plain = loss(cfg(), 0);
    let noisy = MaddpgConfig { target_noise: 0.2, ..cfg() };
    assert_eq!(loss(noisy.clone(), 1), loss(noisy.clone(), 1), "seeded");
    assert_ne!(loss(noisy.clone(), 1), plain, "the noise reaches the TD target");
    assert_ne!(loss(noisy.clone(), 1), loss(noisy.clone(), 2));
    // Clip 0 leaves nothing of the noise: the plain target, bit for bit.
    assert_eq!(loss(MaddpgConfig { target_noise_clip: 0.0, ..noisy }, 1), plain);
    // Without target noise the rng is not drawn from.
    let mut m = learner(27);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    m.update(&b, &mut rng).unwrap();
    assert_eq!(rng.random::<u64>(), ChaCha8Rng::seed_from_u64(3).random::<u64>());
}

#[test]
fn twin_config_and_parameters_must_agree() {
    let one = learner(29);
    let err = Maddpg::from_checkpoint(&twin_cfg(), one.to_checkpoint()).unwrap_err().to_string();
    assert!(err.contains("twin-critics"), "{err}");
}

// ---------- the PD output prior ----------

/// obs_dim(2) of the env: the prior reads floats 4 + 2i, 5 + 2i, so D = 3 is too short.
const D_ENV: usize = 12;

fn prior_learner(seed: u64) -> Maddpg {
    MaddpgConfig { actor_prior: ActorPrior::Pd, ..cfg() }.init(N, D_ENV, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

#[test]
fn pd_prior_losses_and_gradients_match_the_reference() {
    assert_update_matches_the_reference(prior_learner(3), &random_batch(N, D_ENV, 9, 4));
}

/// Finite-difference gradients of the critics' loss, then one update's critic and actor losses,
/// against the f64 reference (whatever prior the learner has).
fn assert_update_matches_the_reference(mut m: Maddpg, b: &Batch) {
    let (l, before_online, target) = (m.layout().clone(), f64s(m.params()), f64s(m.target_params()));
    let gamma = m.config().gamma;
    let critic_total = |p: &[f64]| (0..N).map(|i| ref_critic_loss(&l, p, &target, b, gamma, i)).sum::<f64>();
    assert_gradients_match(m.clone(), b, &critic_total, 3);
    let stats = m.update(b, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    for i in 0..N {
        let want = ref_critic_loss(&l, &before_online, &target, b, gamma, i);
        assert_close(stats.critic_loss[i] as f64, want, 1e-5, 1e-4, "critic loss");
    }
    assert_actor_loss_matches(&m, &before_online, &stats, b);
}

#[test]
fn pd_prior_changes_the_action_and_a_prior_free_reference_sees_it() {
    // The same weights with and without the prior act differently on an observation whose own
    // landmark is away from the agent (so the prior cannot be silently dropped on some path).
    let with = prior_learner(11);
    let l = with.layout().clone();
    assert_eq!(l.actor_prior, ActorPrior::Pd);
    let mut obs = vec![0.0f32; N * D_ENV];
    obs[4] = 0.3; // agent 0's landmark 0.3 m to its right
    obs[D_ENV + 4 + 2 + 1] = -0.2; // agent 1's landmark 0.2 m below it
    let mut a = vec![0.0; N * 2];
    with.act_deterministic(&obs, &mut a).unwrap();
    for i in 0..N {
        let o = f64s(&obs[i * D_ENV..(i + 1) * D_ENV]);
        let want = ref_act(&l, &f64s(with.params()), i, &o);
        let bare = ref_act(&l.clone().with_prior(ActorPrior::None), &f64s(with.params()), i, &o);
        for c in 0..2 {
            assert_close(a[2 * i + c] as f64, want[c], 1e-6, 1e-5, "action with prior");
        }
        assert!((want[0] - bare[0]).abs() + (want[1] - bare[1]).abs() > 0.1, "{want:?} vs {bare:?}");
    }
}

#[test]
fn prior_config_and_parameters_must_agree() {
    let m = prior_learner(1);
    let err = Maddpg::from_checkpoint(&cfg(), m.to_checkpoint()).unwrap_err().to_string();
    assert!(err.contains("maddpg.actor-prior") && err.contains("pd") && err.contains("none"), "{err}");
    // An observation shorter than the env's cannot hold the own-landmark floats: an error, not a panic.
    let short = MaddpgConfig { actor_prior: ActorPrior::Pd, ..cfg() }.init(N, D, &mut ChaCha8Rng::seed_from_u64(1));
    let err = short.unwrap_err().to_string();
    assert!(err.contains("maddpg.actor-prior") && err.contains(">= 12"), "{err}");
}

// ---------- the scripted prior and the zero output layer ----------

/// obs_dim(2) + the context's two features: the scripted prior reads the wait distance too.
const D_CTX: usize = 14;

fn scripted_learner(seed: u64, init: ActorOutputInit) -> Maddpg {
    prior_learner_with(ActorPrior::Scripted, seed, init)
}

fn prior_learner_with(prior: ActorPrior, seed: u64, init: ActorOutputInit) -> Maddpg {
    let cfg = MaddpgConfig { actor_prior: prior, actor_output_init: init, ..cfg() };
    cfg.init(N, D_CTX, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
}

#[test]
fn scripted_prior_losses_and_gradients_match_the_reference() {
    let cases = [ActorOutputInit::Uniform, ActorOutputInit::Zero]
        .into_iter()
        .flat_map(|init| [ActorPrior::Scripted, ActorPrior::ScriptedExact].map(move |p| (p, init)));
    for (prior, init) in cases {
        // Observations in [-1, 1]: agents within 0.36 m of each other (repulsion on) and not,
        // landmarks nearer and farther than the wait distance (float 12).
        assert_update_matches_the_reference(prior_learner_with(prior, 5, init), &random_batch(N, D_CTX, 9, 6));
    }
}

#[test]
fn a_zero_output_layer_starts_on_the_prior_with_the_uniform_draws_elsewhere() {
    let (u, z) = (scripted_learner(7, ActorOutputInit::Uniform), scripted_learner(7, ActorOutputInit::Zero));
    let l = z.layout().clone();
    for (k, s) in l.specs.iter().enumerate() {
        let (a, b) = (&u.params()[s.offset..s.offset + s.len], &z.params()[s.offset..s.offset + s.len]);
        if k == ix::A_B3 || k == ix::A_W3 {
            assert!(b.iter().all(|&x| x == 0.0), "{}", s.name);
            assert!(a.iter().any(|&x| x != 0.0), "{}", s.name);
        } else {
            assert_eq!(a, b, "{}", s.name);
        }
    }
    assert_eq!(z.params(), z.target_params());
    // Agent 0 0.5 m left of its landmark, waiting 0.2 m short; agent 1 0.1 m from agent 0
    // (repulsion) and on its landmark; one agent moving.
    let mut obs = vec![0.0f32; N * D_CTX];
    obs[0] = 0.1; // agent 0's vx
    obs[4] = 0.5;
    obs[8] = 0.1; // agent 1 relative to agent 0
    obs[12] = 0.2; // agent 0's wait distance
    obs[D_CTX + 6] = 0.0; // agent 1's landmark: where it stands
    obs[D_CTX + 8] = -0.1; // agent 0 relative to agent 1
    let mut a = vec![0.0; N * 2];
    z.act_deterministic(&obs, &mut a).unwrap();
    let mut snap = z.actor_snapshot();
    let mut s = vec![0.0; N * 2];
    snap.act_deterministic(&obs, &mut s).unwrap();
    // By hand: agent 0: 8 * (0.5 - 0.2) - 0.1 - 4 * 0.26 / 0.36 = -0.58889 in x, 0 in y;
    // agent 1: +4 * 0.26 / 0.36 = 2.88889 in x, 0 in y.
    let want = [(-0.58889f64).tanh(), 0.0, 2.88889f64.tanh(), 0.0];
    for k in 0..4 {
        assert_close(a[k] as f64, want[k], 1e-4, 0.0, "zero-init action = tanh(scripted)");
        assert_eq!(a[k], s[k]);
    }
    for i in 0..N {
        let o = f64s(&obs[i * D_CTX..(i + 1) * D_CTX]);
        let r = ref_act(&l, &f64s(z.params()), i, &o);
        assert_close(a[2 * i] as f64, r[0], 1e-6, 1e-5, "reference");
    }
}

#[test]
fn the_scripted_prior_needs_the_context_float() {
    let err = MaddpgConfig { actor_prior: ActorPrior::Scripted, ..cfg() }
        .init(N, D_ENV, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap_err()
        .to_string();
    assert!(err.contains("maddpg.actor-prior") && err.contains(">= 13"), "{err}");
}

#[test]
fn scripted_exact_with_a_zero_output_layer_acts_as_the_clipped_controller() {
    let z = prior_learner_with(ActorPrior::ScriptedExact, 7, ActorOutputInit::Zero);
    // The observation of the zero-output test above: unclipped x actions -0.58889 and 2.88889.
    let mut obs = vec![0.0f32; N * D_CTX];
    obs[0] = 0.1;
    obs[4] = 0.5;
    obs[8] = 0.1;
    obs[12] = 0.2;
    obs[D_CTX + 8] = -0.1;
    let mut a = vec![0.0; N * 2];
    z.act_deterministic(&obs, &mut a).unwrap();
    let mut s = vec![0.0; N * 2];
    z.actor_snapshot().act_deterministic(&obs, &mut s).unwrap();
    assert_eq!(a, s);
    let want = [-0.58889, 0.0, 0.999, 0.0];
    for k in 0..4 {
        assert_close(a[k] as f64, want[k], 1e-5, 0.0, "scripted-exact = the clipped law (0.999 at the limit)");
    }
}
