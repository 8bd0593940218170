//! One world: a task, its state, its step counter, and reusable observation/reward buffers.

use rand::RngCore;

use crate::context::{oracle_features, OrderBelief};
use crate::error::EnvError;
use crate::order_context::OrderContext;
use crate::params::{WorldParams, MAX_AGENTS};
use crate::physics;
use crate::scenario::{self, obs_dim, ScenarioParams, GOAL_DIRECTION_SCALE};
use crate::state::WorldState;
use crate::task::Task;

/// Builds an [`Env`]: the scenario parameters and the physical parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvConfig {
    /// Team size, beta, landmark separation, episode length.
    pub scenario: ScenarioParams,
    /// Physical constants (MPE defaults).
    pub world: WorldParams,
}

impl EnvConfig {
    /// Validate and build a world for `task` (whose team size must match).
    pub fn init(&self, task: Task) -> Result<Env, EnvError> {
        self.scenario.validate()?;
        let n = self.scenario.n_agents;
        if task.n_agents() != n {
            return Err(EnvError::range(
                "task",
                format!("{:?}", task.order()),
                format!("must order exactly {n} agents"),
            ));
        }
        Ok(Env {
            cfg: *self,
            task,
            state: WorldState::zeros(n),
            t: 0,
            obs: vec![0.0; n * self.scenario.obs_dim()],
            belief: OrderBelief::new(n),
            rewards: vec![0.0; n],
            clipped: [0.0; 2 * MAX_AGENTS],
        })
    }
}

/// One world of the scenario. `reset` and `step` allocate nothing.
#[derive(Debug, Clone)]
pub struct Env {
    cfg: EnvConfig,
    task: Task,
    state: WorldState,
    t: usize,
    obs: Vec<f32>,
    rewards: Vec<f64>,
    clipped: [f64; 2 * MAX_AGENTS],
    belief: OrderBelief,
}

impl Env {
    /// Start a new episode from `rng` (the env-reset stream); the observation is then `obs()`.
    pub fn reset(&mut self, rng: &mut impl RngCore) {
        scenario::reset(&self.cfg.scenario, &mut self.state, rng);
        self.t = 0;
        self.rewards.fill(0.0);
        self.belief.reset();
        scenario::observe(&self.cfg.world, &self.state, &mut self.obs);
        self.write_extras();
    }

    /// Apply `actions` (agent-major, 2 per agent, clipped to [-1, 1]) for one step; the new
    /// observation and the rewards are then `obs()` and `rewards()`. Returns true when the
    /// episode is over (truncation after `episode_len` steps; there is no other ending).
    #[inline]
    pub fn step(&mut self, actions: &[f32]) -> bool {
        debug_assert_eq!(actions.len(), 2 * self.state.n);
        physics::step(&self.cfg.world, &mut self.state, actions, &mut self.clipped);
        scenario::observe(&self.cfg.world, &self.state, &mut self.obs);
        let d = scenario::distances(&self.state);
        let collisions = scenario::collisions(&self.cfg.world, &self.state);
        let beta = self.cfg.scenario.beta;
        scenario::reward_from(&d, &collisions, &self.task, beta, &mut self.rewards);
        if self.cfg.scenario.context == OrderContext::Inferred {
            let contradicted = self.belief.update_with(&d, &collisions, beta, &self.rewards);
            debug_assert_eq!(contradicted, 0, "the env's own rewards contradict every order");
        }
        self.write_extras_with(&d);
        self.t += 1;
        self.t >= self.cfg.scenario.episode_len
    }

    /// Append the context's features, then the goal direction, to every agent's observation
    /// (nothing for the paper's observation).
    fn write_extras(&mut self) {
        if self.cfg.scenario.context != OrderContext::None || self.cfg.scenario.goal_direction {
            self.write_extras_with(&scenario::distances(&self.state));
        }
    }

    /// [`Env::write_extras`] with the distances to the landmarks already computed.
    #[inline]
    fn write_extras_with(&mut self, d: &[f64; MAX_AGENTS]) {
        let ctx = self.cfg.scenario.context;
        let goal = self.cfg.scenario.goal_direction;
        if ctx == OrderContext::None && !goal {
            return;
        }
        let n = self.state.n;
        let base = obs_dim(n);
        let stride = self.cfg.scenario.obs_dim();
        let k = ctx.features();
        for i in 0..n {
            let out = &mut self.obs[i * stride + base..(i + 1) * stride];
            match ctx {
                OrderContext::None => {}
                OrderContext::Oracle => oracle_features(&self.task, i, d, &mut out[..k]),
                OrderContext::Inferred => self.belief.features(i, d, &mut out[..k]),
            }
            if goal {
                let s = &self.state;
                let scale = d[i] + GOAL_DIRECTION_SCALE;
                out[k] = ((s.lx[i] - s.px[i]) / scale) as f32;
                out[k + 1] = ((s.ly[i] - s.py[i]) / scale) as f32;
            }
        }
    }

    /// What the agents have inferred about the order in this episode so far (meaningful with
    /// `OrderContext::Inferred`; otherwise it stays at "nothing known").
    pub fn belief(&self) -> &OrderBelief {
        &self.belief
    }

    /// Observations of all agents, agent-major (`n_agents * obs_dim` floats).
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// Reward of each agent for the last step (zeros right after a reset).
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }
    /// Clipped actions applied in the last step, agent-major.
    pub fn applied_actions(&self) -> &[f64] {
        &self.clipped[..2 * self.state.n]
    }
    /// The physical state.
    pub fn state(&self) -> &WorldState {
        &self.state
    }
    /// Replace the physical state (tests, replays of recorded states); recomputes the observation.
    pub fn set_state(&mut self, state: WorldState) {
        assert_eq!(state.n, self.state.n, "state of another team size");
        self.state = state;
        scenario::observe(&self.cfg.world, &self.state, &mut self.obs);
        self.write_extras();
    }
    /// Steps taken in this episode.
    pub fn t(&self) -> usize {
        self.t
    }
    /// The task (order) rewards are computed for.
    pub fn task(&self) -> &Task {
        &self.task
    }
    /// Switch to another order of the same team (domain randomization, meta-learning).
    pub fn set_task(&mut self, task: Task) -> Result<(), EnvError> {
        if task.n_agents() != self.state.n {
            return Err(EnvError::range("task", format!("{:?}", task.order()), "must order the same agents"));
        }
        self.task = task;
        Ok(())
    }
    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.state.n
    }
    /// Length of one agent's observation.
    pub fn obs_dim(&self) -> usize {
        self.cfg.scenario.obs_dim()
    }
    /// The configuration this world was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
}
