//! `chrono_marl._core.VectorWorld`: the batched world ([`chrono_env::BatchEnv`]) with numpy
//! arrays in and out, stepped with the interpreter released.
use chrono_env::rollout::rollout_rngs;
use chrono_env::BatchEnv;
use numpy::{PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::args::{self, EnvArgs};
use crate::layout::{first_non_finite, transpose};
use crate::pickled;

/// Most worlds one vector env holds: 2^20. At 8 agents that is ~4 GiB of observation buffers;
/// a larger number is more likely a typo than a plan, and would abort on allocation instead of
/// raising.
pub const MAX_ENVS: usize = 1 << 20;

/// Many worlds of one task, stepped together. Its arrays are allocated once and rewritten by
/// every `reset` and `step` (see the Python `VectorEnv` for the contract).
#[pyclass(module = "chrono_marl._core")]
pub struct VectorWorld {
    batch: BatchEnv,
    task_index: usize,
    n_envs: usize,
    n: usize,
    d: usize,
    started: bool,
    closed: bool,
    /// The actions in the batch's feature-major layout.
    actions_fm: Vec<f32>,
    obs: Py<PyArray3<f32>>,
    final_obs: Py<PyArray3<f32>>,
    rewards: Py<PyArray2<f64>>,
    dones: Py<PyArray2<bool>>,
}

/// What `step` returns: the observations, rewards and done flags (the reused arrays).
type StepOut<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<bool>>);

impl VectorWorld {
    fn check_open(&self, what: &str) -> PyResult<()> {
        if self.closed {
            return Err(PyRuntimeError::new_err(format!("{what} after close(): the env is closed")));
        }
        Ok(())
    }

    /// Copy the batch's observations (feature-major) into the world-major `obs` array.
    fn publish_obs(&self, py: Python<'_>) -> PyResult<()> {
        let mut out = self.obs.bind(py).try_readwrite().map_err(|e| PyRuntimeError::new_err(format!("obs: {e}")))?;
        let out = out.as_slice_mut().map_err(|e| PyRuntimeError::new_err(format!("obs: {e}")))?;
        transpose(self.batch.obs(), self.n * self.d, self.n_envs, out);
        Ok(())
    }
}

#[pymethods]
impl VectorWorld {
    /// `num_envs` worlds of catalogue task `task`; world `e`'s resets come from ChaCha8 stream
    /// `e` of `seed` until `reset` reseeds them.
    #[new]
    #[pyo3(signature = (num_envs, task, n_agents, beta, context, max_cycles, seed, goal_direction=false))]
    #[allow(clippy::too_many_arguments)] // the Python constructor's arguments, one per parameter
    fn new(
        py: Python<'_>,
        num_envs: i64,
        task: i64,
        n_agents: i64,
        beta: f64,
        context: &str,
        max_cycles: i64,
        seed: &Bound<'_, PyAny>,
        goal_direction: bool,
    ) -> PyResult<Self> {
        let num_envs = args::count("num_envs", num_envs)?;
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(args::value_error(format!("num_envs = {num_envs}: must be between 1 and {MAX_ENVS}")));
        }
        let (cfg, t) = EnvArgs { task, n_agents, beta, context, max_cycles, goal_direction }.config()?;
        let seed = args::seed("seed", seed)?;
        let mut batch = BatchEnv::new(&cfg, t, num_envs, seed).map_err(args::env_error)?;
        batch.keep_final_obs(true);
        let d = cfg.scenario.obs_dim();
        let n_agents = cfg.scenario.n_agents;
        Ok(VectorWorld {
            batch,
            task_index: task as usize,
            n_envs: num_envs,
            n: n_agents,
            d,
            started: false,
            closed: false,
            actions_fm: vec![0.0; num_envs * n_agents * 2],
            obs: PyArray3::zeros(py, [num_envs, n_agents, d], false).unbind(),
            final_obs: PyArray3::zeros(py, [num_envs, n_agents, d], false).unbind(),
            rewards: PyArray2::zeros(py, [num_envs, n_agents], false).unbind(),
            dones: PyArray2::zeros(py, [num_envs, n_agents], false).unbind(),
        })
    }

    /// Reset every world. `seed`: None (go on with each world's stream), an int `s` (world `e`
    /// from ChaCha8 stream `e` of `s`, so world 0 plays `chrono rollout --seed s`), or one int
    /// per world (world `e` plays the episodes of `chrono rollout --seed seed[e]`). Returns the
    /// observations array.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        self.check_open("reset()")?;
        match seed {
            None => {}
            Some(s) if s.is_instance_of::<pyo3::types::PyInt>() => self.batch.reseed(args::seed("seed", s)?),
            Some(s) => {
                let len = s.len().map_err(|_| {
                    args::value_error(format!(
                        "seed: must be None, an int or {} ints (one per world), got {}",
                        self.n_envs,
                        args::type_name(s)
                    ))
                })?;
                if len != self.n_envs {
                    return Err(args::value_error(format!(
                        "seed: {len} seeds for {} worlds, must be one per world",
                        self.n_envs
                    )));
                }
                let mut rngs = Vec::with_capacity(len);
                for (e, v) in s.try_iter()?.enumerate() {
                    rngs.push(rollout_rngs(args::seed(&format!("seed[{e}]"), &v?)?).0);
                }
                for (e, r) in rngs.into_iter().enumerate() {
                    self.batch.set_env_rng(e, r).map_err(args::env_error)?;
                }
            }
        }
        py.detach(|| self.batch.reset_all());
        self.started = true;
        self.publish_obs(py)?;
        self.rewards.bind(py).readwrite().as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?.fill(0.0);
        self.dones.bind(py).readwrite().as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?.fill(false);
        Ok(self.obs.bind(py).clone())
    }

    /// Step every world with `actions`, a C-contiguous float32 `(num_envs, n_agents, 2)` array.
    /// Returns `(obs, rewards, dones)`, the env's own arrays, rewritten in place by every call.
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<StepOut<'py>> {
        self.check_open("step()")?;
        if !self.started {
            return Err(PyRuntimeError::new_err("step() before reset(): call reset() first"));
        }
        let (ne, n, d) = (self.n_envs, self.n, self.d);
        let a = args::array::<f32>("actions", actions, &[ne, n, 2])?;
        let a = a.as_slice().map_err(|e| args::value_error(format!("actions: {e}")))?;
        let obs = self.obs.bind(py);
        let rewards = self.rewards.bind(py);
        let mut obs_rw = obs.try_readwrite().map_err(|e| PyRuntimeError::new_err(format!("obs: {e}")))?;
        let mut rew_rw = rewards.try_readwrite().map_err(|e| PyRuntimeError::new_err(format!("rewards: {e}")))?;
        let obs_out = obs_rw.as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let rew_out = rew_rw.as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let (batch, fm) = (&mut self.batch, &mut self.actions_fm);
        // Everything from here to the outputs is plain memory: free the interpreter meanwhile.
        let done = py.detach(|| {
            if let Some(bad) = first_non_finite(a, n) {
                return Err(bad);
            }
            transpose(a, ne, 2 * n, fm);
            let done = batch.step(fm);
            transpose(batch.obs(), n * d, ne, obs_out);
            transpose(batch.rewards(), n, ne, rew_out);
            Ok(done)
        });
        let done = done.map_err(|bad| args::value_error(format!("actions: {bad}, must be a finite number")))?;
        drop((obs_rw, rew_rw));
        self.dones.bind(py).readwrite().as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?.fill(done);
        if done {
            let mut fin = self.final_obs.bind(py).readwrite();
            let fin = fin.as_slice_mut().map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            let last = self.batch.final_obs().expect("kept since construction");
            py.detach(|| transpose(last, n * d, ne, fin));
        }
        Ok((obs.clone(), rewards.clone(), self.dones.bind(py).clone()))
    }

    /// The observations each world's last finished episode ended with, float32
    /// `(num_envs, n_agents, obs_dim)`; rewritten when a step returns `dones` true.
    #[getter]
    fn final_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        self.final_obs.bind(py).clone()
    }
    /// Close the env: later `reset`/`step` calls raise `RuntimeError`.
    fn close(&mut self) {
        self.closed = true;
    }

    /// The constructor's arguments, for `pickle` and `copy` (the seed is in the state).
    fn __getnewargs__(&self) -> (usize, usize, usize, f64, &'static str, usize, u64, bool) {
        let sp = &self.batch.config().scenario;
        (self.n_envs, self.task_index, self.n, sp.beta, sp.context.name(), sp.episode_len, 0, sp.goal_direction)
    }

    /// The batch's whole state (crate::pickled): a copy goes on bit for bit as this one.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let mut w = pickled::begin("VectorWorld");
        w.blob(&self.batch.to_bytes());
        let done = self.dones.bind(py).readonly().as_slice().map_err(|e| PyRuntimeError::new_err(e.to_string()))?[0];
        for flag in [self.started, self.closed, done] {
            w.u64(u64::from(flag));
        }
        Ok(PyBytes::new(py, &w.0))
    }

    /// Put the batch in a state of [`VectorWorld::__getstate__`] and publish its arrays; a
    /// `ValueError` for a state of another version or a damaged one (the env is then unchanged).
    fn __setstate__(&mut self, py: Python<'_>, state: &Bound<'_, PyBytes>) -> PyResult<()> {
        let mut r = pickled::open(state.as_bytes(), "VectorWorld")?;
        let mut batch = self.batch.clone();
        batch.restore_bytes(r.blob().map_err(pickled::corrupt)?).map_err(pickled::corrupt)?;
        let mut flags = [false; 3];
        for f in flags.iter_mut() {
            *f = match r.u64().map_err(pickled::corrupt)? {
                0 => false,
                1 => true,
                _ => return Err(pickled::corrupt("flags")),
            };
        }
        r.end().map_err(pickled::corrupt)?;
        self.batch = batch;
        [self.started, self.closed] = [flags[0], flags[1]];
        let (n, d, ne) = (self.n, self.d, self.n_envs);
        self.publish_obs(py)?;
        let err = |e: numpy::AsSliceError| PyRuntimeError::new_err(e.to_string());
        transpose(self.batch.rewards(), n, ne, self.rewards.bind(py).readwrite().as_slice_mut().map_err(err)?);
        self.dones.bind(py).readwrite().as_slice_mut().map_err(err)?.fill(flags[2]);
        if let Some(last) = self.batch.final_obs() {
            transpose(last, n * d, ne, self.final_obs.bind(py).readwrite().as_slice_mut().map_err(err)?);
        }
        Ok(())
    }
    /// Number of worlds.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n_envs
    }
    /// Team size.
    #[getter]
    fn n_agents(&self) -> usize {
        self.n
    }
    /// Length of one agent's observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.d
    }
    /// Steps taken in the current episode (all worlds share it).
    #[getter]
    fn t(&self) -> usize {
        self.batch.t()
    }
    /// True after `close()`.
    #[getter]
    fn closed(&self) -> bool {
        self.closed
    }
}
