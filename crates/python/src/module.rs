//! The native module `chrono_marl._core`.
use pyo3::prelude::*;

use crate::catalogue::{obs_dim, split, tasks, ScriptedController};
use crate::vector::{VectorWorld, MAX_ENVS};
use crate::world::{World, DEFAULT_SEED};

#[pymodule]
#[pyo3(name = "_core")]
fn core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<World>()?;
    m.add_class::<VectorWorld>()?;
    m.add_class::<ScriptedController>()?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(split, m)?)?;
    m.add_function(wrap_pyfunction!(obs_dim, m)?)?;
    m.add("MIN_AGENTS", chrono_env::MIN_AGENTS)?;
    m.add("MAX_AGENTS", chrono_env::MAX_AGENTS)?;
    m.add("EPISODE_LEN", chrono_env::scenario::EPISODE_LEN)?;
    m.add("DEFAULT_SEED", DEFAULT_SEED)?;
    m.add("MAX_ENVS", MAX_ENVS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
