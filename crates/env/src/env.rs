//! One world: a task, its state, its step counter, and reusable observation/reward buffers.

use rand::RngCore;

use crate::context::{extras_worlds, OrderBelief, StepFacts};
use crate::error::EnvError;
use crate::order_context::OrderContext;
use crate::params::{SquaredThresholds, WorldParams, MAX_AGENTS};
use crate::physics;
use crate::scenario::{self, Positions, ScenarioParams};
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
            scratch: Scratch::default(),
            thresholds: SquaredThresholds::of(&self.world),
        })
    }
}

/// The fields of an [`Env`] a saved world is restored into.
pub(crate) struct EnvParts<'a> {
    pub state: &'a mut WorldState,
    pub t: &'a mut usize,
    pub rewards: &'a mut [f64],
    pub clipped: &'a mut [f64],
    pub obs: &'a mut [f32],
    pub belief: &'a mut OrderBelief,
}

/// The per-step arrays of one world's step that are not its state (forces, distances,
/// collision counts, occupied flags), on the stack.
#[derive(Debug, Clone, Copy, Default)]
struct Scratch {
    fx: [f64; MAX_AGENTS],
    fy: [f64; MAX_AGENTS],
    dist: [f64; MAX_AGENTS],
    hits: [f64; MAX_AGENTS],
    occ: [f32; MAX_AGENTS],
}

/// One world of the scenario. `reset` and `step` allocate nothing.
///
/// Its step is the batched world's ([`crate::BatchEnv`]), stage for stage: the same functions
/// of physics.rs, scenario.rs and context.rs over world-major arrays, here with one world (whose
/// arrays are its [`WorldState`]'s), so the two worlds cannot drift apart. The stages are
/// inlined into a step compiled for each team size, where the world and agent counts are
/// constants: the batch's loops become the straight-line code of one small world.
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
    scratch: Scratch,
    thresholds: SquaredThresholds,
}

impl Env {
    /// Start a new episode from `rng` (the env-reset stream); the observation is then `obs()`.
    pub fn reset(&mut self, rng: &mut impl RngCore) {
        scenario::reset(&self.cfg.scenario, &mut self.state, rng);
        self.t = 0;
        self.rewards.fill(0.0);
        self.belief.reset();
        self.observe(false);
    }

    /// Apply `actions` (agent-major, 2 per agent, clipped to [-1, 1]) for one step; the new
    /// observation and the rewards are then `obs()` and `rewards()`. Returns true when the
    /// episode is over (truncation after `episode_len` steps; there is no other ending).
    #[inline]
    pub fn step(&mut self, actions: &[f32]) -> bool {
        debug_assert_eq!(actions.len(), 2 * self.state.n);
        match self.state.n {
            2 => self.step_team::<2>(actions),
            3 => self.step_team::<3>(actions),
            4 => self.step_team::<4>(actions),
            5 => self.step_team::<5>(actions),
            6 => self.step_team::<6>(actions),
            7 => self.step_team::<7>(actions),
            _ => self.step_team::<MAX_AGENTS>(actions),
        }
    }

    /// [`Env::step`] for a team of `N` agents (`N` is the team size, 2..=`MAX_AGENTS` as
    /// [`ScenarioParams::validate`] checks it): the shared stages with one world and `N` agents
    /// as constants.
    #[inline(always)]
    fn step_team<const N: usize>(&mut self, actions: &[f32]) -> bool {
        let (p, sc, s) = (&self.cfg.world, &mut self.scratch, &mut self.state);
        let actions = &actions[..2 * N];
        for (c, a) in self.clipped[..2 * N].iter_mut().zip(actions) {
            *c = physics::clip_action(*a);
        }
        physics::action_forces_worlds(p, 1, actions, &mut sc.fx[..N], &mut sc.fy[..N]);
        physics::contact_forces_worlds(
            p,
            N,
            1,
            (&s.px[..N], &s.py[..N]),
            (&mut sc.fx[..N], &mut sc.fy[..N]),
            &mut sc.dist,
        );
        physics::integrate_worlds(
            p,
            (&mut s.px[..N], &mut s.py[..N]),
            (&mut s.vx[..N], &mut s.vy[..N]),
            (&sc.fx[..N], &sc.fy[..N]),
        );
        let w = Positions::of_team(s, N);
        scenario::distances_worlds(&w, &mut sc.dist[..N]);
        scenario::collisions_worlds(self.thresholds.touch2, &w, &mut sc.hits[..N]);
        scenario::reward_worlds(
            N,
            1,
            &self.task,
            self.cfg.scenario.beta,
            &sc.dist[..N],
            &sc.hits[..N],
            &mut self.rewards[..N],
        );
        self.observe_team::<N>(true);
        self.t += 1;
        self.t >= self.cfg.scenario.episode_len
    }

    /// The observation of the state as it is: the paper's features, then the observation
    /// options' (after a step, `stepped`: the belief first takes the step's evidence; the
    /// distances and collision counts are the step's), for the world's team size.
    fn observe(&mut self, stepped: bool) {
        match self.state.n {
            2 => self.observe_team::<2>(stepped),
            3 => self.observe_team::<3>(stepped),
            4 => self.observe_team::<4>(stepped),
            5 => self.observe_team::<5>(stepped),
            6 => self.observe_team::<6>(stepped),
            7 => self.observe_team::<7>(stepped),
            _ => self.observe_team::<MAX_AGENTS>(stepped),
        }
    }

    /// [`Env::observe`] for a team of `N` agents, the counts constants as in [`Env::step_team`].
    #[inline(always)]
    fn observe_team<const N: usize>(&mut self, stepped: bool) {
        let (sc, s) = (&mut self.scratch, &self.state);
        let w = Positions::of_team(s, N);
        let stride = self.cfg.scenario.obs_dim();
        let obs = &mut self.obs[..N * stride];
        scenario::occupancy_worlds(self.thresholds.occupied2, &w, &mut sc.occ[..N]);
        scenario::observe_worlds(&w, (&s.vx[..N], &s.vy[..N]), &sc.occ[..N], stride, obs);
        let sp = &self.cfg.scenario;
        if sp.context == OrderContext::None && !sp.goal_direction {
            return;
        }
        if !stepped {
            scenario::distances_worlds(&w, &mut sc.dist[..N]);
        }
        let facts = StepFacts { w, dist: &sc.dist[..N], hits: &sc.hits[..N], rewards: &self.rewards[..N] };
        let contradicted = extras_worlds(sp, &self.task, &facts, std::slice::from_mut(&mut self.belief), stepped, obs);
        debug_assert_eq!(contradicted, 0, "the env's own rewards contradict every order");
    }

    /// The fields a saved world is restored into (crate::saved).
    pub(crate) fn parts_mut(&mut self) -> EnvParts<'_> {
        let n = self.state.n;
        EnvParts {
            state: &mut self.state,
            t: &mut self.t,
            rewards: &mut self.rewards,
            clipped: &mut self.clipped[..2 * n],
            obs: &mut self.obs,
            belief: &mut self.belief,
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
        self.observe(false);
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
