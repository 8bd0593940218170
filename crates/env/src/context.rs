//! Task inference: what each agent can know about the order from what it observes, appended to
//! its observation (beyond the paper: the paper's agents see no order information).
//!
//! The order is not in the observation, but it shows in the rewards. Agent `i`'s reward is
//! `R_i = -d_i - c_i - beta max(0, d_p - d_i)` (paper eq. 2-5), and agent `i` observes every
//! quantity in it but the precedent `p`: `d_i` (its landmark relative to itself), every other
//! agent's distance to its own landmark (all landmarks and all agents relative to itself), and
//! its collision count `c_i` (the others' positions; the radii are constants). So its order
//! penalty `pen_i = -(R_i + d_i + c_i)` is known after every step, and a candidate precedent `j`
//! is consistent with it when `beta max(0, d_j - d_i) = pen_i` ("first", no precedent, when
//! `pen_i = 0`). Each agent keeps the candidates consistent with every step of the episode so
//! far, plus what the others' candidates imply (the order is a permutation: a precedent precedes
//! one agent only, and one agent is first).
//!
//! The feature is **optimistic**: agent `i` is told to wait for the *least* demanding candidate,
//! `h_i = min_{c in S_i} d_c` with `d_first = 0`. An agent that is wrongly optimistic moves
//! ahead of its precedent, and the very next step's penalty names the precedent exactly (one
//! positive penalty leaves one candidate, generically). A pessimistic feature (the largest
//! candidate) never earns that evidence: two agents waiting for each other stay deadlocked.
//!
//! The belief starts empty-handed at every reset: a policy gets no memory across episodes.
//! The inference is computed by the env from its own state (the same numbers the agent could
//! compute from its observation, in f64), so it is exact up to a tolerance for rounding.

use crate::order_context::{OrderContext, CONTEXT_FEATURES};
use crate::params::{WorldParams, MAX_AGENTS};
use crate::scenario::{self, obs_dim, Positions, ScenarioParams, GOAL_DIRECTION_FEATURES, GOAL_DIRECTION_SCALE};
use crate::state::WorldState;
use crate::task::Task;

/// Absolute tolerance when matching a predicted order penalty to the observed one. The env
/// computes both from the same f64 distances; their difference is rounding (~1e-15 here).
pub const PENALTY_TOLERANCE: f64 = 1e-9;

/// Bit of "no precedent: this agent is first" in a candidate set (bits 0..MAX_AGENTS are agents).
const FIRST: u16 = 1 << MAX_AGENTS;

/// Each agent's set of candidate precedents, as bits (agent `j` = bit `j`, first = bit 8).
/// Fixed size, no heap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OrderBelief {
    n: usize,
    cand: [u16; MAX_AGENTS],
}

impl OrderBelief {
    /// Nothing known yet: any other agent, or none, may be each agent's precedent.
    pub fn new(n: usize) -> Self {
        let mut b = OrderBelief { n, cand: [0; MAX_AGENTS] };
        b.reset();
        b
    }

    /// Forget everything (a new episode).
    pub fn reset(&mut self) {
        let all = (1u16 << self.n) - 1;
        for i in 0..self.n {
            self.cand[i] = FIRST | (all & !(1 << i));
        }
    }

    /// Agent `i`'s candidate set (bit `j` = agent `j`, bit `MAX_AGENTS` = first).
    pub fn candidates(&self, i: usize) -> u16 {
        self.cand[i]
    }

    /// Team size.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The belief with these candidate sets (a saved one, crate::saved), if they can be one:
    /// every set non-empty, within the team and without the agent itself.
    pub fn from_candidates(n: usize, cand: &[u16]) -> Option<Self> {
        let mut b = OrderBelief::new(n);
        if cand.len() != n {
            return None;
        }
        for (i, &c) in cand.iter().enumerate() {
            if c == 0 || c & !(b.cand[i]) != 0 {
                return None;
            }
            b.cand[i] = c;
        }
        Some(b)
    }

    /// Agent `i`'s precedent when exactly one candidate is left (`Some(None)` = known to be first).
    pub fn known(&self, i: usize) -> Option<Option<usize>> {
        let c = self.cand[i];
        if c.count_ones() != 1 {
            return None;
        }
        Some(if c == FIRST { None } else { Some(c.trailing_zeros() as usize) })
    }

    /// True when `task` is consistent with every agent's candidates.
    pub fn admits(&self, task: &Task) -> bool {
        (0..self.n).all(|i| {
            let bit = match task.precedent(i) {
                Some(p) => 1 << p,
                None => FIRST,
            };
            self.cand[i] & bit != 0
        })
    }

    /// Narrow the candidates with one step's evidence: the post-step state and every agent's
    /// reward for it. With `beta = 0` rewards carry no order information and nothing changes.
    /// Returns how many agents' evidence contradicted every candidate left (0 with this env's
    /// own rewards; such an agent keeps its candidates).
    pub fn update(&mut self, p: &WorldParams, s: &WorldState, beta: f64, rewards: &[f64]) -> usize {
        self.update_with(&scenario::distances(s), &scenario::collisions(p, s), beta, rewards)
    }

    /// [`OrderBelief::update`] from the step's distances and collision counts, as the reward
    /// computed them.
    pub fn update_with(
        &mut self,
        d: &[f64; MAX_AGENTS],
        collisions: &[u32; MAX_AGENTS],
        beta: f64,
        rewards: &[f64],
    ) -> usize {
        if beta <= 0.0 {
            return 0;
        }
        let mut contradicted = 0;
        let n = self.n;
        for i in 0..n {
            let pen = -(rewards[i] + d[i] + collisions[i] as f64);
            let mut keep = 0u16;
            if pen.abs() <= PENALTY_TOLERANCE {
                keep |= FIRST;
            }
            for j in (0..n).filter(|&j| j != i) {
                let predicted = scenario::order_penalty(d[i], Some(d[j]), beta);
                if (predicted - pen).abs() <= PENALTY_TOLERANCE {
                    keep |= 1 << j;
                }
            }
            let narrowed = self.cand[i] & keep;
            // An empty set would mean the evidence contradicts every order: it cannot happen with
            // this env's rewards (tested); keep the old set rather than lose the agent's belief.
            if narrowed != 0 {
                self.cand[i] = narrowed;
            } else {
                contradicted += 1;
            }
        }
        self.propagate();
        contradicted
    }

    /// The order is a permutation: a known precedent (or a known first agent) is nobody else's,
    /// and when only one agent can be first, it is.
    fn propagate(&mut self) {
        let n = self.n;
        for _ in 0..n {
            let before = self.cand;
            for i in 0..n {
                let c = self.cand[i];
                if c.count_ones() == 1 {
                    for k in (0..n).filter(|&k| k != i) {
                        if self.cand[k] & !c != 0 {
                            self.cand[k] &= !c;
                        }
                    }
                }
            }
            let mut first_count = 0;
            let mut last = 0;
            for i in 0..n {
                if self.cand[i] & FIRST != 0 {
                    first_count += 1;
                    last = i;
                }
            }
            if first_count == 1 {
                self.cand[last] = FIRST;
            }
            if self.cand == before {
                break;
            }
        }
    }

    /// Write agent `i`'s features: the optimistic wait distance `min_{c in S_i} d_c` (first = 0)
    /// and whether the precedent is known.
    pub fn features(&self, i: usize, d: &[f64; MAX_AGENTS], out: &mut [f32]) {
        let c = self.cand[i];
        let wait = if c & FIRST != 0 {
            0.0
        } else {
            (0..self.n).filter(|&j| c & (1 << j) != 0).map(|j| d[j]).fold(f64::INFINITY, f64::min)
        };
        out[0] = wait as f32;
        out[1] = if c.count_ones() == 1 { 1.0 } else { 0.0 };
    }
}

/// Oracle features of agent `i`: the true precedent's distance (0 when first), known = 1.
pub fn oracle_features(task: &Task, i: usize, d: &[f64; MAX_AGENTS], out: &mut [f32]) {
    out[0] = task.precedent(i).map_or(0.0, |p| d[p]) as f32;
    out[1] = 1.0;
}

/// What an observation option needs of the step of `ne` worlds (world-major arrays, `i ne + e`).
#[derive(Debug, Clone, Copy)]
pub struct StepFacts<'a> {
    /// The positions.
    pub w: Positions<'a>,
    /// Every agent's distance to its landmark.
    pub dist: &'a [f64],
    /// Every agent's collision count.
    pub hits: &'a [f64],
    /// Every agent's reward for the step.
    pub rewards: &'a [f64],
}

/// The observation options of every world, written once for the single and the batched world:
/// with `update` (after a step) each world's [`OrderBelief`] first takes the step's evidence,
/// then agent `i`'s context features ([`OrderContext`]) and goal direction go after the paper's
/// [`obs_dim`]`(n)` features of its `sp.obs_dim()`, feature-major as
/// [`scenario::observe_worlds`] writes them. Nothing for the paper's observation. Returns the
/// number of agents whose evidence contradicted every order (0 with the env's own rewards).
#[inline(always)]
pub fn extras_worlds(
    sp: &ScenarioParams,
    task: &Task,
    f: &StepFacts<'_>,
    beliefs: &mut [OrderBelief],
    update: bool,
    obs: &mut [f32],
) -> usize {
    let (ctx, goal) = (sp.context, sp.goal_direction);
    if ctx == OrderContext::None && !goal {
        return 0;
    }
    let (n, ne) = (f.w.n, f.w.ne);
    let (base, stride, k) = (obs_dim(n), sp.obs_dim(), ctx.features());
    let mut contradicted = 0;
    for (e, belief) in beliefs.iter_mut().enumerate().take(ne) {
        let at = |i: usize| i * ne + e;
        let mut d = [0.0; MAX_AGENTS];
        for (i, d) in d.iter_mut().enumerate().take(n) {
            *d = f.dist[at(i)];
        }
        if update && ctx == OrderContext::Inferred {
            let (mut c, mut r) = ([0u32; MAX_AGENTS], [0.0; MAX_AGENTS]);
            for i in 0..n {
                (c[i], r[i]) = (f.hits[at(i)] as u32, f.rewards[at(i)]);
            }
            contradicted += belief.update_with(&d, &c, sp.beta, &r[..n]);
        }
        for i in 0..n {
            let mut out = [0.0f32; CONTEXT_FEATURES + GOAL_DIRECTION_FEATURES];
            match ctx {
                OrderContext::None => {}
                OrderContext::Oracle => oracle_features(task, i, &d, &mut out[..k]),
                OrderContext::Inferred => belief.features(i, &d, &mut out[..k]),
            }
            if goal {
                let scale = d[i] + GOAL_DIRECTION_SCALE;
                out[k] = ((f.w.lx[at(i)] - f.w.px[at(i)]) / scale) as f32;
                out[k + 1] = ((f.w.ly[at(i)] - f.w.py[at(i)]) / scale) as f32;
            }
            for (x, v) in out.iter().enumerate().take(stride - base) {
                obs[(i * stride + base + x) * ne + e] = *v;
            }
        }
    }
    contradicted
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{obs_dim, ScenarioParams};
    use crate::{EnvConfig, OrderContext, Policy, RandomPolicy, ScriptedPolicy, CONTEXT_FEATURES};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn state(agents: &[(f64, f64)], landmarks: &[(f64, f64)]) -> WorldState {
        let mut s = WorldState::zeros(agents.len());
        for (i, (&(x, y), &(lx, ly))) in agents.iter().zip(landmarks).enumerate() {
            (s.px[i], s.py[i], s.lx[i], s.ly[i]) = (x, y, lx, ly);
        }
        s
    }

    fn rewards(s: &WorldState, task: &Task, beta: f64) -> Vec<f64> {
        let mut r = vec![0.0; s.n];
        scenario::reward(&WorldParams::default(), s, task, beta, &mut r);
        r
    }

    #[test]
    fn a_fresh_belief_admits_every_order() {
        for n in 2..=4 {
            let b = OrderBelief::new(n);
            for k in 0..crate::task_count(n) {
                assert!(b.admits(&Task::from_index(n, k).unwrap()));
            }
            for i in 0..n {
                assert_eq!(b.known(i), None);
                assert_eq!(b.candidates(i).count_ones() as usize, n, "n - 1 agents and first");
            }
        }
    }

    #[test]
    fn one_positive_penalty_names_the_precedent_and_the_permutation_does_the_rest() {
        // Order (0, 1, 2): agent 1 sits on its landmark while agent 0 (its precedent, 1.0 m away)
        // and agent 2 (0.5 m away) are not there yet.
        let task = Task::from_order(&[0, 1, 2]).unwrap();
        let s = state(&[(1.0, 0.0), (0.0, 1.0), (-1.5, 0.0)], &[(0.0, 0.0), (0.0, 1.0), (-1.0, 0.0)]);
        let mut b = OrderBelief::new(3);
        assert_eq!(b.update(&WorldParams::default(), &s, 3.0, &rewards(&s, &task, 3.0)), 0);
        assert_eq!(b.known(1), Some(Some(0)), "penalty 3 * (1.0 - 0) matches agent 0 only");
        // Agent 2 paid 3 * (d_1 - d_2)^+ = 0 and agent 0 nothing: both still ambiguous, but 0 can
        // no longer be agent 2's precedent (it is 1's).
        assert_eq!(b.candidates(2) & 1, 0);
        assert!(b.admits(&task));
        // Agent 2 on its landmark, agent 1 away: agent 2 learns its precedent is 1, so agent 0 is first.
        let s = state(&[(1.0, 0.0), (0.0, 1.8), (-1.0, 0.0)], &[(0.0, 0.0), (0.0, 1.0), (-1.0, 0.0)]);
        assert_eq!(b.update(&WorldParams::default(), &s, 3.0, &rewards(&s, &task, 3.0)), 0);
        assert_eq!(b.known(2), Some(Some(1)));
        assert_eq!(b.known(0), Some(None), "the only agent left that can be first");
    }

    #[test]
    fn features_are_optimistic_and_say_when_the_precedent_is_known() {
        let mut b = OrderBelief::new(3);
        let mut d = [0.0; MAX_AGENTS];
        d[..3].copy_from_slice(&[0.5, 0.9, 0.2]);
        let mut out = [9.0f32; 2];
        b.features(0, &d, &mut out);
        assert_eq!(out, [0.0, 0.0], "first is possible: wait for nobody");
        b.cand[0] = 0b110; // agent 1 or agent 2
        b.features(0, &d, &mut out);
        assert_eq!(out, [0.2, 0.0], "the least demanding candidate: agent 2 at 0.2 m");
        b.cand[0] = 0b010;
        b.features(0, &d, &mut out);
        assert_eq!(out, [0.9, 1.0]);
    }

    #[test]
    fn beta_zero_carries_no_order_information() {
        let task = Task::from_order(&[0, 1, 2]).unwrap();
        let s = state(&[(1.0, 0.0), (0.0, 1.0), (-1.5, 0.0)], &[(0.0, 0.0), (0.0, 1.0), (-1.0, 0.0)]);
        let mut b = OrderBelief::new(3);
        b.update(&WorldParams::default(), &s, 0.0, &rewards(&s, &task, 0.0));
        assert_eq!(b, OrderBelief::new(3));
    }

    /// The property everything rests on: over whole episodes of random and scripted play, every
    /// team size and order, the true order is never excluded and the evidence never contradicts
    /// itself; and the scripted controller's episodes pin most precedents down.
    #[test]
    fn the_true_order_survives_every_step_and_is_mostly_found() {
        for n in 2..=4 {
            for beta in [0.5, 1.0, 3.0] {
                let cfg = EnvConfig {
                    scenario: ScenarioParams {
                        n_agents: n,
                        beta,
                        context: OrderContext::Inferred,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                let (mut known, mut total) = (0, 0);
                for k in 0..crate::task_count(n) {
                    let task = Task::from_index(n, k).unwrap();
                    let mut env = cfg.init(task).unwrap();
                    let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
                    let mut acts = vec![0f32; 2 * n];
                    for episode in 0..6 {
                        env.reset(&mut rng);
                        let mut scripted = ScriptedPolicy::new(task, beta);
                        let mut replay = OrderBelief::new(n);
                        loop {
                            if episode % 2 == 0 {
                                RandomPolicy.act(env.obs(), &mut acts, &mut rng);
                            } else {
                                scripted.act(env.obs(), &mut acts, &mut rng);
                            }
                            let done = env.step(&acts);
                            let wrong = replay.update(&WorldParams::default(), env.state(), beta, env.rewards());
                            assert_eq!(wrong, 0, "n {n} beta {beta} task {k}");
                            assert_eq!(&replay, env.belief(), "the env keeps the same belief");
                            assert!(env.belief().admits(&task), "n {n} beta {beta} task {k} t {}", env.t());
                            if done {
                                break;
                            }
                        }
                        for i in 0..n {
                            total += 1;
                            known += usize::from(env.belief().known(i).is_some());
                        }
                    }
                }
                assert!(known * 2 > total, "n {n} beta {beta}: only {known} of {total} precedents found");
            }
        }
    }

    #[test]
    fn oracle_features_are_the_true_precedents_distance() {
        let task = Task::from_order(&[2, 0, 1]).unwrap();
        let cfg = EnvConfig {
            scenario: ScenarioParams { beta: 3.0, context: OrderContext::Oracle, ..Default::default() },
            ..Default::default()
        };
        let mut env = cfg.init(task).unwrap();
        env.reset(&mut ChaCha8Rng::seed_from_u64(3));
        let (stride, base) = (env.obs_dim(), obs_dim(3));
        assert_eq!(stride, base + CONTEXT_FEATURES);
        let s = env.state();
        for (i, want) in [(0, s.dist_to_landmark(2)), (1, s.dist_to_landmark(0)), (2, 0.0)] {
            assert_eq!(env.obs()[i * stride + base], want as f32, "agent {i}");
            assert_eq!(env.obs()[i * stride + base + 1], 1.0);
        }
    }
}
