//! Python arguments to chrono values: the scenario, seeds, and numpy arrays of actions and
//! observations, each refused with a `ValueError` that names the argument.
use chrono_env::{EnvConfig, EnvError, OrderContext, ScenarioParams, Task, WorldSpec};
use numpy::{
    Element, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A `ValueError` with `msg`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// An env error (its message names the parameter) as a `ValueError`.
pub fn env_error(e: EnvError) -> PyErr {
    value_error(e.to_string())
}

/// What every env constructor takes, as Python spells it.
#[derive(Debug, Clone, Copy)]
pub struct EnvArgs<'a> {
    /// Task index in the catalogue of `n_agents` agents.
    pub task: i64,
    /// Team size.
    pub n_agents: i64,
    /// Order-penalty coefficient.
    pub beta: f64,
    /// "none", "inferred" or "oracle".
    pub context: &'a str,
    /// Steps per episode.
    pub max_cycles: i64,
    /// Append the direction to each agent's own landmark to its observation.
    pub goal_direction: bool,
}

impl EnvArgs<'_> {
    /// Validate, then the world's config and task; errors name the Python argument.
    pub fn config(&self) -> PyResult<(EnvConfig, Task)> {
        let n_agents = count("n_agents", self.n_agents)?;
        let task = count("task", self.task)?;
        let context = OrderContext::parse(self.context).map_err(env_error)?;
        let max_cycles = count("max_cycles", self.max_cycles)?;
        let scenario = ScenarioParams {
            n_agents,
            beta: self.beta,
            context,
            episode_len: max_cycles,
            goal_direction: self.goal_direction,
            ..Default::default()
        };
        let spelled = |key: &str| match key {
            "agents" => "n_agents".to_string(),
            "episode-len" => "max_cycles".to_string(),
            other => other.to_string(),
        };
        WorldSpec { scenario, task }.resolve().map_err(|e| env_error(e.renamed(spelled)))
    }
}

/// A Python int that counts or indexes something: >= 0 (a negative one is a `ValueError`
/// naming `name`, not pyo3's `OverflowError` for an unsigned argument).
pub fn count(name: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| value_error(format!("{name} = {v}: must be >= 0")))
}

/// A Python int as a seed: 0 ..= 2^64 - 1 (ChaCha8's seed is a u64).
pub fn seed(name: &str, v: &Bound<'_, PyAny>) -> PyResult<u64> {
    let wide: i128 = v
        .extract()
        .map_err(|_| value_error(format!("{name}: must be an int between 0 and 2**64 - 1, got {}", type_name(v))))?;
    u64::try_from(wide).map_err(|_| value_error(format!("{name} = {wide}: must be between 0 and 2**64 - 1")))
}

/// The Python type name of `v`, for messages.
pub fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// Shape as Python prints it: `(4, 3, 2)`, `(2,)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// `v` as a read-only borrow of a C-contiguous numpy array of `T` with exactly `shape`; anything
/// else (a list, another dtype, another shape, a strided view) is a `ValueError` naming `name`,
/// what was given and what is expected. No conversion: a batch is never copied silently.
pub fn array<'py, T: Element>(
    name: &str,
    v: &Bound<'py, PyAny>,
    shape: &[usize],
) -> PyResult<PyReadonlyArrayDyn<'py, T>> {
    // The fast path checks only what it must; the messages are built when something is wrong
    // (numpy's dtype names come from Python code, microseconds each).
    if let Ok(typed) = v.cast::<PyArrayDyn<T>>() {
        if typed.shape() == shape && typed.is_c_contiguous() {
            return typed.try_readonly().map_err(|e| value_error(format!("{name}: {e}")));
        }
    }
    Err(array_error::<T>(name, v, shape))
}

/// What is wrong with `v` as the array [`array`] wants.
fn array_error<T: Element>(name: &str, v: &Bound<'_, PyAny>, shape: &[usize]) -> PyErr {
    let want = numpy::dtype::<T>(v.py());
    let want_name = want.str().map(|s| s.to_string()).unwrap_or_default();
    let expect = format!("a numpy {want_name} array of shape {}", shape_text(shape));
    let Ok(untyped) = v.cast::<PyUntypedArray>() else {
        return value_error(format!("{name}: expected {expect}, got {}", type_name(v)));
    };
    if !untyped.dtype().is_equiv_to(&want) {
        let got = untyped.dtype().str().map(|s| s.to_string()).unwrap_or_default();
        return value_error(format!("{name}: dtype {got}, expected {expect}"));
    }
    if untyped.shape() != shape {
        return value_error(format!("{name}: shape {}, expected {expect}", shape_text(untyped.shape())));
    }
    value_error(format!("{name}: not C-contiguous (pass np.ascontiguousarray({name}))"))
}
