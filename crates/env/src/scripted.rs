//! A hand-written controller: the honest "what good looks like" reference for learned policies.
//!
//! It reads only what a learned actor reads (each agent's own observation) plus the task order:
//! a PD law drives each agent to its landmark, a short-range repulsion keeps agents apart, and an
//! agent whose precedent is still far from its own landmark holds back at the precedent's
//! distance, so that it never gets the order penalty.

use nalgebra::Vector2;
use rand_chacha::ChaCha8Rng;

use crate::error::EnvError;
use crate::order_context::OrderContext;
use crate::policy::Policy;
use crate::scenario::{obs_dim, own_landmark_obs, ScenarioParams, VELOCITY_OBS};
use crate::task::Task;

type V2 = Vector2<f64>;

/// Gains of the scripted controller. The defaults were chosen on training task 0, beta = 1,
/// reset seeds 10_000..10_200 (never the evaluation seeds) by `examples/tune_scripted.rs`:
/// -21.7 at beta = 1 (the best of its grid, -21.5, needs 50% larger gains for 1% more).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedGains {
    /// Action per metre of remaining distance.
    pub kp: f64,
    /// Action per m/s of velocity (damping term).
    pub kd: f64,
    /// Action of the repulsion at contact.
    pub repulsion: f64,
    /// Centre distance below which two agents repel each other, m.
    pub safe_distance: f64,
}

/// Default [`ScriptedGains::kp`], action per metre (also the gain of chrono_maddpg's PD actor
/// prior, which is this controller's PD law without repulsion or hold-back).
pub const DEFAULT_KP: f64 = 8.0;
/// Default [`ScriptedGains::kd`], action per m/s.
pub const DEFAULT_KD: f64 = 1.0;

impl Default for ScriptedGains {
    fn default() -> Self {
        ScriptedGains { kp: DEFAULT_KP, kd: DEFAULT_KD, repulsion: 4.0, safe_distance: 0.36 }
    }
}

/// The scripted joint policy for one task (and its beta: agents hold back only when beta > 1).
#[derive(Debug, Clone)]
pub struct ScriptedPolicy {
    task: Task,
    hold_back: bool,
    gains: ScriptedGains,
    from_context: bool,
}

impl ScriptedPolicy {
    /// A controller for `task`; it holds agents back only when `beta > 1`: with beta <= 1 the
    /// reward `-d_i - beta max(0, d_p - d_i)` never pays for waiting.
    pub fn new(task: Task, beta: f64) -> Self {
        ScriptedPolicy { task, hold_back: beta > 1.0, gains: ScriptedGains::default(), from_context: false }
    }
    /// The same controller without the order: each agent holds back at the wait distance of
    /// its observation's context features ([`crate::context`]) instead of its true precedent's
    /// distance. On an env with `OrderContext::Inferred` it measures what inferring the order from
    /// rewards costs a controller that otherwise knows what to do. `task` only gives the team size.
    ///
    /// The wait distance is the first float after the paper's observation, so `scenario` must
    /// have a context (`inferred` or `oracle`): without one that float is absent, or, with
    /// `goal-direction`, a different feature that would be misread silently.
    pub fn order_free(task: Task, scenario: &ScenarioParams) -> Result<Self, EnvError> {
        if scenario.context == OrderContext::None {
            return Err(EnvError::range(
                "env.context",
                scenario.context.name(),
                "the order-free scripted controller reads the context's wait distance: needs \"inferred\" or \"oracle\"",
            ));
        }
        if task.n_agents() != scenario.n_agents {
            return Err(EnvError::range(
                "env.agents",
                scenario.n_agents,
                format!("must match the task's {} agents", task.n_agents()),
            ));
        }
        Ok(ScriptedPolicy { from_context: true, ..Self::new(task, scenario.beta) })
    }
    /// The same with explicit gains.
    pub fn with_gains(task: Task, beta: f64, gains: ScriptedGains) -> Self {
        ScriptedPolicy { task, hold_back: beta > 1.0, gains, from_context: false }
    }
}

impl Policy for ScriptedPolicy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32], _rng: &mut ChaCha8Rng) {
        let n = self.task.n_agents();
        // The stride may exceed obs_dim(n) when a context's features follow.
        let d = obs.len() / n;
        let g = self.gains;
        for i in 0..n {
            let o = &obs[i * d..(i + 1) * d];
            // Hold back at the precedent's own distance to its landmark.
            let hold = if !self.hold_back {
                0.0
            } else if self.from_context {
                // `order_free` checked the scenario has a context; a shorter observation here is a
                // caller feeding another env's observations, a bug, so index and let it panic.
                context_wait_distance(o, n)
            } else {
                match self.task.precedent(i) {
                    Some(q) => (landmark_obs(o, q) - other_obs(o, n, i, q)).norm(),
                    None => 0.0,
                }
            };
            let a = unclipped_action(o, n, i, hold, &g);
            actions[2 * i] = a.x.clamp(-1.0, 1.0) as f32;
            actions[2 * i + 1] = a.y.clamp(-1.0, 1.0) as f32;
        }
    }
}

/// Agent `i`'s landmark `k` relative to it, read from its observation `o` (own landmark: `k = i`).
fn landmark_obs(o: &[f32], k: usize) -> V2 {
    let c = own_landmark_obs(k);
    V2::new(o[c] as f64, o[c + 1] as f64)
}

/// Agent `j`'s position relative to agent `i` (`j != i`), read from `i`'s observation `o`.
fn other_obs(o: &[f32], n: usize, i: usize, j: usize) -> V2 {
    let c = 4 + 2 * n + 2 * (j - usize::from(j > i));
    V2::new(o[c] as f64, o[c + 1] as f64)
}

/// The wait distance of an observation's order context ([`crate::context`]): the first float
/// after the paper's observation. Panics if `o` has no float there.
pub fn context_wait_distance(o: &[f32], n: usize) -> f64 {
    o[obs_dim(n)] as f64
}

/// Agent `i`'s scripted action before it is clipped to the action box, from its own observation
/// `o` (the paper's layout first) in an `n`-agent team: the PD law towards its landmark, stopping
/// `hold` metres short of it, plus the repulsion from agents closer than `safe_distance`.
/// [`ScriptedPolicy`] clips it to `[-1, 1]`; chrono_maddpg's `scripted` actor prior adds it
/// before the actor's tanh, so both use this one law.
pub fn unclipped_action(o: &[f32], n: usize, i: usize, hold: f64, g: &ScriptedGains) -> V2 {
    let vel = V2::new(o[VELOCITY_OBS] as f64, o[VELOCITY_OBS + 1] as f64);
    let to_goal = landmark_obs(o, i);
    let dist = to_goal.norm();
    let travel = if dist > hold && dist > 0.0 { to_goal * ((dist - hold) / dist) } else { V2::zeros() };
    let mut a = travel * g.kp - vel * g.kd;
    for j in (0..n).filter(|&j| j != i) {
        let away = -other_obs(o, n, i, j);
        let r = away.norm();
        if r < g.safe_distance && r > 0.0 {
            a += away * (g.repulsion * (g.safe_distance - r) / (g.safe_distance * r));
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_free_needs_a_context_and_the_right_team() {
        let task = Task::from_index(3, 4).unwrap();
        let paper = ScenarioParams::default();
        let err = ScriptedPolicy::order_free(task, &paper).unwrap_err().to_string();
        assert!(err.starts_with("env.context = none:"), "{err}");
        // goal-direction adds floats after the paper's observation, but not a wait distance.
        let goal = ScenarioParams { goal_direction: true, ..paper };
        assert!(ScriptedPolicy::order_free(task, &goal).is_err());
        for context in [OrderContext::Inferred, OrderContext::Oracle] {
            assert!(ScriptedPolicy::order_free(task, &ScenarioParams { context, ..paper }).is_ok());
        }
        let n4 = ScenarioParams { n_agents: 4, context: OrderContext::Inferred, ..paper };
        let err = ScriptedPolicy::order_free(task, &n4).unwrap_err().to_string();
        assert!(err.starts_with("env.agents = 4:"), "{err}");
    }
}
