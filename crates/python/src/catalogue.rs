//! The task catalogue and the scripted controller, so Python code has chrono's references.
use chrono_env::rollout::rollout_rngs;
use chrono_env::{OrderContext, Policy, ScenarioParams, ScriptedPolicy, Split, Task};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand_chacha::ChaCha8Rng;

use crate::args::{self, env_error};
use crate::layout::first_non_finite_entry;

/// Every order of `n_agents` agents, in catalogue order: `tasks(3)[4] == (2, 0, 1)`.
#[pyfunction]
#[pyo3(signature = (n_agents=3))]
pub fn tasks(n_agents: usize) -> PyResult<Vec<Vec<usize>>> {
    chrono_env::task::check_agents("n_agents", n_agents).map_err(env_error)?;
    (0..chrono_env::task_count(n_agents))
        .map(|t| Task::from_index(n_agents, t).map(|t| t.order()).map_err(env_error))
        .collect()
}

/// The train/test split of the catalogue: `(train, test)` task indices (the paper's for 3
/// agents: train 0-3, test 4 and 5).
#[pyfunction]
#[pyo3(signature = (n_agents=3))]
pub fn split(n_agents: usize) -> PyResult<(Vec<usize>, Vec<usize>)> {
    chrono_env::task::check_agents("n_agents", n_agents).map_err(env_error)?;
    let s = Split::default_for(n_agents);
    Ok((s.train, s.test))
}

/// Length of one agent's observation for `n_agents` agents, `context` and `goal_direction`.
#[pyfunction]
#[pyo3(signature = (n_agents=3, context="none", goal_direction=false))]
pub fn obs_dim(n_agents: usize, context: &str, goal_direction: bool) -> PyResult<usize> {
    chrono_env::task::check_agents("n_agents", n_agents).map_err(env_error)?;
    let context = OrderContext::parse(context).map_err(env_error)?;
    Ok(ScenarioParams { n_agents, context, goal_direction, ..Default::default() }.obs_dim())
}

/// chrono's hand-written controller (`chrono rollout --policy scripted`): a PD law to each
/// agent's landmark, repulsion between close agents, and, when beta > 1, holding back while the
/// precedent is still far. With `reads_context=True` it is `scripted-inferred`: it knows no
/// order and waits at the distance the observation's context features give (needs
/// `context="inferred"` or `"oracle"`).
#[pyclass(module = "chrono_marl._core")]
pub struct ScriptedController {
    policy: ScriptedPolicy,
    n: usize,
    d: usize,
    /// The controller draws nothing; the policy interface wants a stream anyway.
    rng: ChaCha8Rng,
}

#[pymethods]
impl ScriptedController {
    #[new]
    #[pyo3(signature = (task, n_agents=3, beta=1.0, context="none", reads_context=false))]
    fn new(task: i64, n_agents: i64, beta: f64, context: &str, reads_context: bool) -> PyResult<Self> {
        let max_cycles = chrono_env::scenario::EPISODE_LEN as i64;
        let (cfg, t) = args::EnvArgs { task, n_agents, beta, context, max_cycles, goal_direction: false }.config()?;
        let (scenario, n_agents) = (cfg.scenario, cfg.scenario.n_agents);
        let policy = if reads_context {
            ScriptedPolicy::order_free(t, &scenario).map_err(env_error)?
        } else {
            ScriptedPolicy::new(t, beta)
        };
        Ok(ScriptedController { policy, n: n_agents, d: scenario.obs_dim(), rng: rollout_rngs(0).1 })
    }

    /// Actions for `obs`: float32 `(n_agents, obs_dim)` gives `(n_agents, 2)`, a batch
    /// `(num_envs, n_agents, obs_dim)` gives `(num_envs, n_agents, 2)` (new float32 arrays).
    /// A NaN or an infinity in `obs` is a `ValueError` naming its index.
    fn act<'py>(&mut self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let (n, d) = (self.n, self.d);
        let shape = match obs.cast::<PyUntypedArray>() {
            Ok(a) if a.ndim() == 3 => vec![a.shape()[0], n, d],
            _ => vec![n, d],
        };
        let o = args::array::<f32>("obs", obs, &shape)?;
        let o = o.as_slice().map_err(|e| args::value_error(format!("obs: {e}")))?;
        if let Some((index, value)) = first_non_finite_entry(o, &shape) {
            let index = index.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", ");
            return Err(args::value_error(format!("obs[{index}] is {value}, must be a finite number")));
        }
        let mut out = vec![0f32; o.len() / d * 2];
        for (ob, a) in o.chunks_exact(n * d).zip(out.chunks_exact_mut(2 * n)) {
            self.policy.act(ob, a, &mut self.rng);
        }
        let mut out_shape = shape;
        *out_shape.last_mut().expect("2 or 3 dims") = 2;
        PyArray1::from_vec(py, out).reshape(out_shape)
    }
}
