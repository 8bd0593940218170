"""Many chrono worlds stepped at once on numpy arrays."""

from __future__ import annotations

import numpy as np
from gymnasium.spaces import Box

from ._core import VectorWorld


class VectorEnv:
    """``num_envs`` worlds of one task, stepped together by chrono's batched world.

    - ``reset(seed=None)`` -> ``obs``; ``step(actions)`` -> ``(obs, rewards, dones)``.
    - ``actions``: a C-contiguous float32 ``(num_envs, n_agents, 2)`` array (forces, clipped to
      [-1, 1]); any other dtype, shape or layout, or a NaN/infinite value, is a ``ValueError``
      (nothing is converted silently).
    - ``obs``: float32 ``(num_envs, n_agents, obs_dim)``; ``rewards``: float64
      ``(num_envs, n_agents)``; ``dones``: bool ``(num_envs, n_agents)``.
    - **The returned arrays are the env's own and are rewritten in place by the next ``reset``
      or ``step``** (no allocation per step): copy what you keep (``obs.copy()``).
    - Auto-reset: every world has the same episode length and all are reset together. The step
      that ends an episode returns ``dones`` all true and the first observation of the next
      episode in ``obs``; the observation the episode ended with is in ``final_obs`` (rewritten
      at each episode's end), for learners that bootstrap from it.
    - Seeds: world ``e`` draws its resets from ChaCha8 stream ``e`` of ``seed``; ``reset(seed=s)``
      reseeds so (world 0 then plays ``chrono rollout --seed s``), and ``reset(seed=[s_0, ...])``
      gives world ``e`` the reset stream of ``chrono rollout --seed s_e``.
    - ``step`` releases the GIL while the worlds step (other Python threads run meanwhile).
    - Every observation option of :func:`chrono_marl.parallel_env` (``context="none"``,
      ``"inferred"``, ``"oracle"``; ``goal_direction``): the batched world steps with the single
      world's step, so each world equals a ``parallel_env`` reset from the same stream.
    """

    def __init__(
        self,
        num_envs: int,
        task: int = 0,
        n_agents: int = 3,
        beta: float = 1.0,
        context: str = "none",
        max_cycles: int = 25,
        seed: int = 0,
        goal_direction: bool = False,
    ):
        self._world = VectorWorld(num_envs, task, n_agents, beta, context, max_cycles, seed, goal_direction)
        self.goal_direction = goal_direction
        self.num_envs, self.n_agents, self.task, self.beta, self.max_cycles = num_envs, n_agents, task, beta, max_cycles
        d = self._world.obs_dim
        self.obs_dim = d
        self.single_observation_space = Box(-np.inf, np.inf, (d,), np.float32)
        self.single_action_space = Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = Box(-np.inf, np.inf, (num_envs, n_agents, d), np.float32)
        self.action_space = Box(-1.0, 1.0, (num_envs, n_agents, 2), np.float32)

    def reset(self, seed=None) -> np.ndarray:
        """Reset every world (see the class doc for ``seed``); returns ``obs`` (reused array)."""
        return self._world.reset(seed)

    def step(self, actions: np.ndarray):
        """Step every world; returns ``(obs, rewards, dones)`` (reused arrays)."""
        return self._world.step(actions)

    @property
    def final_obs(self) -> np.ndarray:
        """The observations the last finished episode ended with (reused array)."""
        return self._world.final_obs

    @property
    def t(self) -> int:
        """Steps taken in the current episode (shared by all worlds)."""
        return self._world.t

    def close(self):
        self._world.close()


def vector_env(num_envs: int, **kwargs) -> VectorEnv:
    """A :class:`VectorEnv`: ``vector_env(num_envs, task=0, n_agents=3, beta=1.0,
    context="none", max_cycles=25, seed=0, goal_direction=False)``."""
    return VectorEnv(num_envs, **kwargs)
