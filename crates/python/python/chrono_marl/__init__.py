"""chrono's multi-agent chronological-planning world, from Python.

N agents must occupy N landmarks in a given order (a task) in the particle world of OpenAI's
MPE (``core.py`` physics, bit-exact), simulated in Rust:

- :func:`parallel_env` -- a PettingZoo ``ParallelEnv`` (and :func:`env`, its AEC form);
- :func:`vector_env` -- many worlds stepped at once on numpy arrays, the interpreter released;
- :func:`tasks`, :func:`split`, :class:`ScriptedController` -- the task catalogue and chrono's
  hand-written controller, the references chrono's own results are measured against.
"""

from ._core import (
    DEFAULT_SEED,
    EPISODE_LEN,
    MAX_AGENTS,
    MAX_ENVS,
    MIN_AGENTS,
    ScriptedController,
    __version__,
    obs_dim,
    split,
    tasks,
)
from .parallel import ChronoParallelEnv, env, parallel_env
from .vector import VectorEnv, vector_env

__all__ = [
    "ChronoParallelEnv",
    "DEFAULT_SEED",
    "EPISODE_LEN",
    "MAX_AGENTS",
    "MAX_ENVS",
    "MIN_AGENTS",
    "ScriptedController",
    "VectorEnv",
    "__version__",
    "env",
    "obs_dim",
    "parallel_env",
    "split",
    "tasks",
    "vector_env",
]
