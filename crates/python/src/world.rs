//! `chrono_marl._core.World`: one world (a [`chrono_env::Env`]) for the PettingZoo
//! `ParallelEnv`, with its reset stream and, when rendering, the frames of the episode so far.
use chrono_env::params::MAX_AGENTS;
use chrono_env::rollout::rollout_rngs;
use chrono_env::Env;
use chrono_render::{Episode, Frame, Style};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyString};
use rand_chacha::ChaCha8Rng;

use crate::args::{self, EnvArgs};
use crate::layout::first_non_finite;
use crate::pickled;

/// Seed of the first reset when none is given: a fixed one, so that an unseeded env is as
/// deterministic as a seeded one (chrono draws nothing from the operating system).
pub const DEFAULT_SEED: u64 = 0;

/// Where a world is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Built, never reset.
    New,
    /// In an episode.
    Running,
    /// The last step ended the episode (truncation).
    Ended,
    /// `close()` was called.
    Closed,
}

impl Phase {
    /// The phase as a number, for a pickled state.
    fn code(self) -> u64 {
        self as u64
    }

    /// The phase of [`Phase::code`].
    fn from_code(c: u64) -> Option<Phase> {
        [Phase::New, Phase::Running, Phase::Ended, Phase::Closed].into_iter().find(|p| p.code() == c)
    }

    /// The `RuntimeError` of stepping in this phase, if stepping is not allowed.
    fn step_error(self) -> Option<PyErr> {
        let msg = match self {
            Phase::Running => return None,
            Phase::New => "step() before reset(): call reset() first",
            Phase::Ended => "step() after the episode ended (every agent truncated at max_cycles): call reset()",
            Phase::Closed => "step() after close(): the env is closed",
        };
        Some(PyRuntimeError::new_err(msg))
    }
}

/// One chrono world: `reset(seed)`, `step(actions)`, the state, and RGB frames.
///
/// `reset(seed=s)` starts from the same reset stream as `chrono rollout --seed s`, and later
/// resets without a seed continue it, as `chrono rollout --episodes` does: the same seed and
/// actions give the same episodes, bit for bit.
#[pyclass(module = "chrono_marl._core")]
pub struct World {
    env: Env,
    task_index: usize,
    rng: ChaCha8Rng,
    phase: Phase,
    /// The frames of the episode so far, when rendering.
    frames: Option<Vec<Frame>>,
    team_return: f64,
    /// `agent_0` ... `agent_{N-1}`, made once: the keys of every dict `step_agents` returns.
    names: Vec<Py<PyString>>,
    /// The actions of `step_agents`, agent-major.
    actions: Vec<f32>,
}

/// Observations, rewards and whether the episode ended.
type ArrayStep<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f64>>, bool);

/// The five PettingZoo dicts of one step (observations, rewards, terminations, truncations,
/// infos) and whether the episode ended.
type AgentStep<'py> =
    (Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>, bool);

/// Agent `name`'s action from `v`: a numpy float32 or float64 array of shape (2,) (fast), or
/// any other sequence of two numbers; anything else is a `ValueError` naming the agent.
fn agent_action(name: &str, v: &Bound<'_, PyAny>) -> PyResult<[f32; 2]> {
    if let Ok(a) = v.cast::<PyArray1<f32>>() {
        if let Ok(r) = a.try_readonly() {
            if let Ok(&[x, y]) = r.as_slice() {
                return Ok([x, y]);
            }
        }
    }
    if let Ok(a) = v.cast::<PyArray1<f64>>() {
        if let Ok(r) = a.try_readonly() {
            if let Ok(&[x, y]) = r.as_slice() {
                return Ok([x as f32, y as f32]);
            }
        }
    }
    let bad =
        |got: String| args::value_error(format!("actions['{name}']: {got}, expected a float array of shape (2,)"));
    if let Ok(a) = v.cast::<numpy::PyUntypedArray>() {
        use numpy::{PyArrayDescrMethods, PyUntypedArrayMethods};
        let dtype = a.dtype().str().map(|s| s.to_string()).unwrap_or_default();
        if a.shape() != [2] || !matches!(a.dtype().kind(), b'f' | b'i' | b'u') {
            return Err(bad(format!("shape {} dtype {dtype}", args::shape_text(a.shape()))));
        }
    }
    match v.extract::<Vec<f64>>() {
        Ok(xy) if xy.len() == 2 => Ok([xy[0] as f32, xy[1] as f32]),
        Ok(xy) => Err(bad(format!("{} numbers", xy.len()))),
        Err(_) => Err(bad(args::type_name(v))),
    }
}

impl World {
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        PyArray1::from_slice(py, self.env.obs()).reshape([self.env.n_agents(), self.env.obs_dim()])
    }

    /// Step the world with checked actions; record the frame; returns whether the episode ended.
    fn advance(&mut self, a: &[f32]) -> bool {
        let n = self.env.n_agents();
        let done = self.env.step(a);
        if done {
            self.phase = Phase::Ended;
        }
        let rewards = self.env.rewards();
        self.team_return += rewards.iter().sum::<f64>();
        if let Some(f) = self.frames.as_mut() {
            let mut r = [0.0; MAX_AGENTS];
            r[..n].copy_from_slice(rewards);
            f.push(Frame { step: self.env.t(), state: *self.env.state(), rewards: r, team_return: self.team_return });
        }
        done
    }

    fn record_reset(&mut self) {
        self.team_return = 0.0;
        if let Some(f) = self.frames.as_mut() {
            f.clear();
            f.push(Frame::initial(*self.env.state()));
        }
    }
}

#[pymethods]
impl World {
    /// A world of catalogue task `task` for `n_agents` agents; `record` keeps the frames that
    /// `render_rgb` draws.
    #[new]
    #[pyo3(signature = (task, n_agents, beta, context, max_cycles, record, goal_direction=false))]
    fn new(
        py: Python<'_>,
        task: i64,
        n_agents: i64,
        beta: f64,
        context: &str,
        max_cycles: i64,
        record: bool,
        goal_direction: bool,
    ) -> PyResult<Self> {
        let (cfg, t) = EnvArgs { task, n_agents, beta, context, max_cycles, goal_direction }.config()?;
        let env = cfg.init(t).map_err(args::env_error)?;
        let n = env.n_agents();
        Ok(World {
            env,
            task_index: task as usize,
            rng: rollout_rngs(DEFAULT_SEED).0,
            phase: Phase::New,
            frames: record.then(Vec::new),
            team_return: 0.0,
            names: (0..n).map(|i| PyString::new(py, &format!("agent_{i}")).unbind()).collect(),
            actions: vec![0.0; 2 * n],
        })
    }

    /// Start an episode; with `seed`, from the reset stream of that seed. Returns the
    /// observations, `(n_agents, obs_dim)` float32 (a new array).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if self.phase == Phase::Closed {
            return Err(PyRuntimeError::new_err("reset() after close(): the env is closed"));
        }
        if let Some(s) = seed {
            self.rng = rollout_rngs(args::seed("seed", s)?).0;
        }
        self.env.reset(&mut self.rng);
        self.phase = Phase::Running;
        self.record_reset();
        self.observation(py)
    }

    /// One step with `actions`, a float32 `(n_agents, 2)` array (forces, clipped to [-1, 1]).
    /// Returns `(observations, rewards, done)`: new `(n_agents, obs_dim)` float32 and
    /// `(n_agents,)` float64 arrays, and whether the episode ended (truncation at max_cycles).
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<ArrayStep<'py>> {
        if let Some(e) = self.phase.step_error() {
            return Err(e);
        }
        let n = self.env.n_agents();
        let a = args::array::<f32>("actions", actions, &[n, 2])?;
        let a = a.as_slice().map_err(|e| args::value_error(format!("actions: {e}")))?;
        if let Some(bad) = first_non_finite(a, n) {
            return Err(args::value_error(format!(
                "actions: agent_{} {} force is {}, must be a finite number",
                bad.agent,
                if bad.component == 0 { "x" } else { "y" },
                bad.value
            )));
        }
        let done = self.advance(a);
        Ok((self.observation(py)?, PyArray1::from_slice(py, self.env.rewards()), done))
    }

    /// One step from a dict `{agent_name: action}` (one float array of shape (2,) per agent,
    /// float32 is the fast path), returning PettingZoo's five dicts and whether the episode
    /// ended: what `ParallelEnv.step` returns, built here in one call.
    fn step_agents<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyDict>) -> PyResult<AgentStep<'py>> {
        if let Some(e) = self.phase.step_error() {
            return Err(e);
        }
        let n = self.env.n_agents();
        let names: Vec<_> = self.names.iter().map(|s| s.bind(py).clone()).collect();
        for (i, name) in names.iter().enumerate() {
            let Some(v) = actions.get_item(name)? else {
                return Err(args::value_error(format!("actions: no action for {name}")));
            };
            let [x, y] = agent_action(&name.to_cow()?, &v)?;
            if !(x.is_finite() && y.is_finite()) {
                return Err(args::value_error(format!("actions['{name}']: ({x}, {y}), must be finite numbers")));
            }
            (self.actions[2 * i], self.actions[2 * i + 1]) = (x, y);
        }
        if actions.len() != n {
            let unknown: Vec<String> = actions
                .keys()
                .iter()
                .filter(|k| !names.iter().any(|n| n.as_any().eq(k).unwrap_or(false)))
                .map(|k| k.repr().map(|r| r.to_string()).unwrap_or_default())
                .collect();
            return Err(args::value_error(format!("actions: unknown agents [{}]", unknown.join(", "))));
        }
        let a = std::mem::take(&mut self.actions);
        let done = self.advance(&a);
        self.actions = a;
        let (obs, rew, term, trunc, info) =
            (PyDict::new(py), PyDict::new(py), PyDict::new(py), PyDict::new(py), PyDict::new(py));
        let d = self.env.obs_dim();
        for (i, name) in names.iter().enumerate() {
            obs.set_item(name, PyArray1::from_slice(py, &self.env.obs()[i * d..(i + 1) * d]))?;
            rew.set_item(name, self.env.rewards()[i])?;
            term.set_item(name, PyBool::new(py, false))?;
            trunc.set_item(name, PyBool::new(py, done))?;
            info.set_item(name, PyDict::new(py))?;
        }
        Ok((obs, rew, term, trunc, info, done))
    }

    /// The physical state: a dict of float64 `(n_agents,)` arrays `px`, `py`, `vx`, `vy`
    /// (agents, m and m/s) and `lx`, `ly` (landmarks, m).
    fn world_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let s = self.env.state();
        let n = s.n;
        let d = pyo3::types::PyDict::new(py);
        for (k, v) in [("px", &s.px), ("py", &s.py), ("vx", &s.vx), ("vy", &s.vy), ("lx", &s.lx), ("ly", &s.ly)] {
            d.set_item(k, PyArray1::from_slice(py, &v[..n]))?;
        }
        Ok(d)
    }

    /// The actions the last step applied (clipped to [-1, 1]), float64 `(n_agents, 2)`.
    fn applied_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray1::from_slice(py, self.env.applied_actions()).reshape([self.env.n_agents(), 2])
    }

    /// The current step as an RGB image, uint8 `(height, width, 3)`: chrono's raster renderer
    /// (the same picture as a frame of `chrono render --out x.gif`), with the trails so far;
    /// landmark `i` carries the number `i`, as `order` and the title count the agents.
    fn render_rgb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let Some(frames) = self.frames.as_ref() else {
            return Err(PyRuntimeError::new_err("render: this world was built without recording (render_mode=None)"));
        };
        if frames.is_empty() {
            return Err(PyRuntimeError::new_err("render() before reset(): nothing to draw yet"));
        }
        let cfg = self.env.config();
        let ep = Episode {
            task: *self.env.task(),
            beta: cfg.scenario.beta,
            agent_radius: cfg.world.agent_radius,
            episode_len: cfg.scenario.episode_len,
            frames: frames.clone(),
            title: format!("task {} \u{b7} order {}", self.task_index, chrono_render::order_text(self.env.task())),
        };
        let (w, h, rgb) = chrono_render::render_last_frame_rgb(&ep, &Style::default())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        PyArray1::from_vec(py, rgb).reshape([h as usize, w as usize, 3])
    }

    /// Change the episode length; the world must then be reset (its reset stream goes on).
    fn set_max_cycles(&mut self, max_cycles: i64) -> PyResult<()> {
        let max_cycles = args::count("max_cycles", max_cycles)?;
        if max_cycles == 0 {
            return Err(args::value_error("max_cycles = 0: must be at least 1"));
        }
        if self.phase == Phase::Closed {
            return Err(PyRuntimeError::new_err("set_max_cycles() after close(): the env is closed"));
        }
        let mut cfg = *self.env.config();
        cfg.scenario.episode_len = max_cycles;
        self.env = cfg.init(*self.env.task()).map_err(args::env_error)?;
        self.phase = Phase::New;
        Ok(())
    }

    /// Close the world: later `reset`/`step` calls raise `RuntimeError`.
    fn close(&mut self) {
        self.phase = Phase::Closed;
        self.frames = None;
    }

    /// The constructor's arguments, for `pickle` and `copy` (the current `max_cycles`).
    fn __getnewargs__(&self) -> (usize, usize, f64, &'static str, usize, bool, bool) {
        let sp = &self.env.config().scenario;
        (
            self.task_index,
            sp.n_agents,
            sp.beta,
            sp.context.name(),
            sp.episode_len,
            self.frames.is_some(),
            sp.goal_direction,
        )
    }

    /// The world's whole state (crate::pickled): a copy goes on bit for bit as this world.
    fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let mut w = pickled::begin("World");
        w.blob(&self.env.to_bytes());
        w.rng(&self.rng);
        w.u64(self.phase.code());
        w.f64s(&[self.team_return]);
        let frames = self.frames.as_deref().unwrap_or(&[]);
        w.u64(frames.len() as u64);
        let n = self.env.n_agents();
        for f in frames {
            w.u64(f.step as u64);
            for a in [&f.state.px, &f.state.py, &f.state.vx, &f.state.vy, &f.state.lx, &f.state.ly, &f.rewards] {
                w.f64s(&a[..n]);
            }
            w.f64s(&[f.team_return]);
        }
        PyBytes::new(py, &w.0)
    }

    /// Put the world in a state of [`World::__getstate__`]; a `ValueError` for a state of
    /// another version or a damaged one (the world is then unchanged).
    fn __setstate__(&mut self, state: &Bound<'_, PyBytes>) -> PyResult<()> {
        let mut r = pickled::open(state.as_bytes(), "World")?;
        let mut env = self.env.clone();
        env.restore_bytes(r.blob().map_err(pickled::corrupt)?).map_err(pickled::corrupt)?;
        let rng = r.rng().map_err(pickled::corrupt)?;
        let phase = Phase::from_code(r.u64().map_err(pickled::corrupt)?).ok_or_else(|| pickled::corrupt("phase"))?;
        let mut team_return = [0.0];
        r.f64s("team return", &mut team_return).map_err(pickled::corrupt)?;
        let k = r.u64().map_err(pickled::corrupt)? as usize;
        let n = env.n_agents();
        let mut frames = Vec::with_capacity(k.min(1 << 16));
        for _ in 0..k {
            let step = r.u64().map_err(pickled::corrupt)? as usize;
            let mut f = Frame::initial(chrono_env::WorldState::zeros(n));
            f.step = step;
            let s = &mut f.state;
            for (name, a) in [("px", &mut s.px), ("py", &mut s.py), ("vx", &mut s.vx), ("vy", &mut s.vy)] {
                r.f64s(name, &mut a[..n]).map_err(pickled::corrupt)?;
            }
            r.f64s("lx", &mut s.lx[..n]).map_err(pickled::corrupt)?;
            r.f64s("ly", &mut s.ly[..n]).map_err(pickled::corrupt)?;
            r.f64s("rewards", &mut f.rewards[..n]).map_err(pickled::corrupt)?;
            let mut tr = [0.0];
            r.f64s("team return", &mut tr).map_err(pickled::corrupt)?;
            f.team_return = tr[0];
            frames.push(f);
        }
        r.end().map_err(pickled::corrupt)?;
        self.env = env;
        self.rng = rng;
        self.phase = phase;
        self.team_return = team_return[0];
        if let Some(f) = self.frames.as_mut() {
            *f = frames;
        }
        Ok(())
    }

    /// Length of one agent's observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }
    /// Team size.
    #[getter]
    fn n_agents(&self) -> usize {
        self.env.n_agents()
    }
    /// Steps taken in this episode.
    #[getter]
    fn t(&self) -> usize {
        self.env.t()
    }
    /// Steps per episode.
    #[getter]
    fn max_cycles(&self) -> usize {
        self.env.config().scenario.episode_len
    }
    /// The task's order: `order[k]` is the agent that must be k-th.
    #[getter]
    fn order(&self) -> Vec<usize> {
        self.env.task().order()
    }
    /// True after `close()`.
    #[getter]
    fn closed(&self) -> bool {
        self.phase == Phase::Closed
    }
}
