//! An episode as a list of frames, recorded by an [`Observer`] of the one rollout loop.
use chrono_env::params::{AGENT_RADIUS, MAX_AGENTS};
use chrono_env::{scenario, Env, Flow, Observer, Policy, Rollout, Task, Transition, WorldState};
use rand_chacha::ChaCha8Rng;

use crate::error::RenderError;

/// The world at one step: frame 0 is the state after the reset, frame `k` the state after step `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Step number (0 = after the reset).
    pub step: usize,
    /// Positions and velocities.
    pub state: WorldState,
    /// Every agent's reward for this step (zeros in frame 0).
    pub rewards: [f64; MAX_AGENTS],
    /// Sum of all agents' rewards from step 1 to this step (the running team return).
    pub team_return: f64,
}

impl Frame {
    /// The state right after a reset: step 0, no reward yet.
    pub fn initial(state: WorldState) -> Self {
        Frame { step: 0, state, rewards: [0.0; MAX_AGENTS], team_return: 0.0 }
    }

    /// Which agents overlap another agent (centre distance strictly below two radii, the test of
    /// the collision term of the reward, `scenario::reward`).
    pub fn colliding(&self, agent_radius: f64) -> [bool; MAX_AGENTS] {
        scenario::collisions_at_radius(agent_radius, &self.state).map(|c| c > 0)
    }

    /// Which agents are closer to their landmark than their precedent in `task` is to its own:
    /// the order term `beta * max(0, d_p - d_i)` of the reward is positive for them (for any
    /// beta > 0; the mark is drawn whatever beta is, since it is the order that is broken).
    pub fn violating(&self, task: &Task) -> [bool; MAX_AGENTS] {
        let s = &self.state;
        let mut v = [false; MAX_AGENTS];
        for (i, vi) in v.iter_mut().enumerate().take(s.n) {
            if let Some(p) = task.precedent(i) {
                *vi = scenario::order_penalty(s.dist_to_landmark(i), Some(s.dist_to_landmark(p)), 1.0) > 0.0;
            }
        }
        v
    }
}

/// The order as the picture numbers it: the agents' indices (0 to N-1, the numbers their
/// landmarks carry and `chrono tasks` lists) joined by arrows, e.g. `"2→0→1"` for task 4 of 3
/// agents. Titles use it so that a number in the title and on a landmark is the same agent.
pub fn order_text(task: &Task) -> String {
    task.order().iter().map(|a| a.to_string()).collect::<Vec<_>>().join("\u{2192}")
}

/// One episode to draw: its task, the frames, and a title line.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The order the agents had to follow.
    pub task: Task,
    /// Coefficient of the order penalty the rewards were computed with.
    pub beta: f64,
    /// Agent radius, m (collisions are centre distances below twice this).
    pub agent_radius: f64,
    /// Steps per episode (the episode may have been stopped earlier).
    pub episode_len: usize,
    /// Frame 0 (the reset) then one frame per step.
    pub frames: Vec<Frame>,
    /// Shown above the world, e.g. "task 3 · scripted · seed 0"; may be empty.
    pub title: String,
}

impl Episode {
    /// An episode of `task` from hand-made frames (default radius, beta 1, one step per frame).
    pub fn new(task: Task, frames: Vec<Frame>) -> Self {
        let episode_len = frames.len().saturating_sub(1);
        Episode { task, beta: 1.0, agent_radius: AGENT_RADIUS, episode_len, frames, title: String::new() }
    }

    /// Play one episode of `env` with `policy` through [`Rollout::episode`] and record it.
    pub fn record<P: Policy>(
        env: &mut Env,
        policy: &mut P,
        env_rng: &mut ChaCha8Rng,
        policy_rng: &mut ChaCha8Rng,
    ) -> Result<Episode, RenderError> {
        let mut rec = Recorder::default();
        Rollout::new(env).episode(env, policy, &mut rec, env_rng, policy_rng);
        rec.into_episode()
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.task.n_agents()
    }

    /// Check that there is a frame, that every frame has the task's team and that every number
    /// to be drawn is finite.
    pub fn validate(&self) -> Result<(), RenderError> {
        if self.frames.is_empty() {
            return Err(RenderError::Empty);
        }
        let n = self.n_agents();
        for (k, f) in self.frames.iter().enumerate() {
            let s = &f.state;
            if s.n != n {
                return Err(RenderError::TeamSize { frame: k, got: s.n, expected: n });
            }
            let bad = |what: String| RenderError::NonFinite { frame: k, step: f.step, what };
            for i in 0..n {
                for (name, v) in [("agent", s.px[i]), ("agent", s.py[i]), ("landmark", s.lx[i]), ("landmark", s.ly[i])]
                {
                    if !v.is_finite() {
                        return Err(bad(format!("{name} {i} position")));
                    }
                }
            }
            if !f.team_return.is_finite() {
                return Err(bad("the team return".into()));
            }
        }
        if !(self.agent_radius.is_finite() && self.agent_radius > 0.0) {
            return Err(RenderError::Style {
                name: "agent_radius",
                value: self.agent_radius.to_string(),
                allowed: "must be a finite number > 0".into(),
            });
        }
        Ok(())
    }
}

/// An observer that keeps a [`Frame`] per reset and step. Record one episode per recorder:
/// a second reset starts the recording over.
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    task: Option<Task>,
    beta: f64,
    agent_radius: f64,
    episode_len: usize,
    frames: Vec<Frame>,
}

impl Recorder {
    /// The recorded episode; fails when no episode was played.
    pub fn into_episode(self) -> Result<Episode, RenderError> {
        let task = self.task.ok_or(RenderError::Empty)?;
        let ep = Episode {
            task,
            beta: self.beta,
            agent_radius: self.agent_radius,
            episode_len: self.episode_len,
            frames: self.frames,
            title: String::new(),
        };
        ep.validate()?;
        Ok(ep)
    }
}

impl<P: ?Sized> Observer<P> for Recorder {
    fn on_reset(&mut self, env: &Env) {
        let cfg = env.config();
        self.task = Some(*env.task());
        self.beta = cfg.scenario.beta;
        self.agent_radius = cfg.world.agent_radius;
        self.episode_len = cfg.scenario.episode_len;
        self.frames.clear();
        self.frames.reserve(cfg.scenario.episode_len + 1);
        self.frames.push(Frame::initial(*env.state()));
    }

    fn on_step(&mut self, t: &Transition<'_>, _: &mut P) -> Flow {
        let before = self.frames.last().map_or(0.0, |f| f.team_return);
        let mut rewards = [0.0; MAX_AGENTS];
        rewards[..t.rewards.len()].copy_from_slice(t.rewards);
        // Summed reward by reward, as `Rollout::episode` sums its `team_return`, so the last
        // frame shows exactly the return `chrono rollout` prints.
        let team_return = t.rewards.iter().fold(before, |acc, r| acc + r);
        self.frames.push(Frame { step: t.step, state: *t.state, rewards, team_return });
        Flow::Continue
    }
}

#[cfg(test)]
mod tests {
    use chrono_env::params::WorldParams;
    use chrono_env::{EnvConfig, RandomPolicy};
    use rand::SeedableRng;

    use super::*;
    use crate::testutil::{scripted, state, still};

    #[test]
    fn recorder_keeps_the_reset_and_every_step() {
        let ep = scripted(3, 4, 7);
        assert_eq!(ep.frames.len(), 26, "reset + 25 steps");
        for (k, f) in ep.frames.iter().enumerate() {
            assert_eq!(f.step, k);
            assert_eq!(f.state.n, 3);
        }
        assert_eq!(ep.frames[0].team_return, 0.0);
        assert_eq!((ep.beta, ep.episode_len, ep.agent_radius), (1.0, 25, AGENT_RADIUS));
    }

    #[test]
    fn last_frame_shows_exactly_the_rollout_return() {
        let task = Task::from_index(3, 1).unwrap();
        let mut env = EnvConfig::default().init(task).unwrap();
        let seeds = || (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(6));
        let (mut e, mut p) = seeds();
        let stats = Rollout::new(&env).episode(&mut env, &mut RandomPolicy, &mut (), &mut e, &mut p);
        let (mut e, mut p) = seeds();
        let ep = Episode::record(&mut env, &mut RandomPolicy, &mut e, &mut p).unwrap();
        assert_eq!(ep.frames.last().unwrap().team_return.to_bits(), stats.team_return.to_bits());
    }

    #[test]
    fn collisions_are_the_rewards_collisions() {
        // Each agent on its own landmark (d_i = 0) and beta 0: the reward is minus the number of
        // agents it overlaps, so the marks must agree with it around the 0.3 m boundary.
        let (p, task) = (WorldParams::default(), Task::from_order(&[0, 1, 2]).unwrap());
        for gap in [0.1, 0.2999, 0.3, 0.30001, 0.5] {
            let mut s = state([(0.0, 0.0), (gap, 0.0), (0.9, 0.9)]);
            for i in 0..3 {
                (s.lx[i], s.ly[i]) = (s.px[i], s.py[i]);
            }
            let mut r = [0.0; 3];
            chrono_env::scenario::reward(&p, &s, &task, 0.0, &mut r);
            let hit = Frame::initial(s).colliding(AGENT_RADIUS);
            for i in 0..3 {
                assert_eq!(hit[i], r[i] < 0.0, "gap {gap}, agent {i}: reward {}", r[i]);
            }
            assert_eq!(hit[0], gap < 0.3, "gap {gap}");
        }
    }

    #[test]
    fn violations_are_where_the_order_term_is_positive() {
        let (p, task) = (WorldParams::default(), Task::from_order(&[0, 1, 2]).unwrap());
        // Agent 1 sits on its landmark while agent 0 (its precedent) is far from its own.
        let s = state([(0.8, 0.8), (0.0, -0.8), (0.8, -0.2)]);
        let v = Frame::initial(s).violating(&task);
        assert_eq!(&v[..3], &[false, true, false]);
        let (mut r0, mut r1) = ([0.0; 3], [0.0; 3]);
        chrono_env::scenario::reward(&p, &s, &task, 0.0, &mut r0);
        chrono_env::scenario::reward(&p, &s, &task, 1.0, &mut r1);
        for i in 0..3 {
            assert_eq!(v[i], r1[i] < r0[i], "agent {i}: the order term is active exactly when marked");
        }
    }

    #[test]
    fn validate_names_the_frame_and_the_value() {
        let mut ep = still(state([(0.0, 0.0), (0.5, 0.0), (0.9, 0.9)]));
        ep.validate().unwrap();
        ep.frames[0].state.py[2] = f64::NAN;
        let e = ep.validate().unwrap_err().to_string();
        assert_eq!(e, "frame 0 (step 0): agent 2 position is not finite");
        ep.frames.clear();
        assert!(matches!(ep.validate(), Err(RenderError::Empty)));
        assert!(matches!(Recorder::default().into_episode(), Err(RenderError::Empty)));
    }
}
