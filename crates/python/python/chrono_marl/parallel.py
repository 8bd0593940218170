"""The PettingZoo ``ParallelEnv`` over one chrono world, and its AEC form."""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.spaces import Box
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from ._core import World

#: Force per agent: x and y, each in [-1, 1] (the world clips what lies outside, as MPE does).
ACTION_SHAPE = (2,)


class ChronoParallelEnv(ParallelEnv):
    """N agents, N landmarks, one order (``task``): every agent is rewarded for sitting on its
    landmark, penalised for collisions and, by ``beta``, for being closer to its landmark than
    its precedent in the order is to its own.

    Agents are ``agent_0`` ... ``agent_{N-1}``. Observations are float32 ``(5N + 2,)`` vectors
    (own velocity, own position, every landmark and every other agent relative to the agent,
    one occupied flag per landmark), plus 2 floats with ``context="inferred"`` or ``"oracle"``
    (the precedent's wait distance and whether it is known), plus 2 with ``goal_direction=True``
    (the direction to the agent's own landmark, sharp at the landmark: ``chrono rollout
    --goal-direction``). Actions are float32 ``(2,)`` forces
    in [-1, 1]. Episodes end by truncation after ``max_cycles`` steps; nobody terminates.

    ``reset(seed=s)`` starts from the reset stream of ``chrono rollout --seed s``, and resets
    without a seed go on with it, so the same seed and actions give chrono's episodes bit for
    bit. A first reset without any seed uses seed 0 (``DEFAULT_SEED``).

    Observations returned by ``reset`` and ``step`` are fresh arrays: keeping them across
    steps is safe. ``step`` raises ``ValueError`` for a missing, unknown, misshapen or
    non-finite action and ``RuntimeError`` before ``reset``, after the episode ended and after
    ``close``.
    """

    metadata = {"name": "chrono_v0", "render_modes": ["rgb_array"], "render_fps": 5, "is_parallelizable": True}

    def __init__(
        self,
        task: int = 0,
        n_agents: int = 3,
        beta: float = 1.0,
        context: str = "none",
        max_cycles: int = 25,
        render_mode: str | None = None,
        goal_direction: bool = False,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")
        self._world = World(task, n_agents, beta, context, max_cycles, render_mode == "rgb_array", goal_direction)
        self.task, self.n_agents, self.beta, self.context = task, n_agents, beta, context
        self.goal_direction = goal_direction
        #: Steps per episode; a new value takes effect at the next reset.
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents = []
        d = self._world.obs_dim
        self.observation_spaces = {a: Box(-np.inf, np.inf, (d,), np.float32) for a in self.possible_agents}
        self.action_spaces = {a: Box(-1.0, 1.0, ACTION_SHAPE, np.float32) for a in self.possible_agents}

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    @property
    def order(self) -> list[int]:
        """The task's order: ``order[k]`` is the agent that must be k-th."""
        return self._world.order

    def reset(self, seed: int | None = None, options: dict | None = None):
        if self.max_cycles != self._world.max_cycles:
            self._world.set_max_cycles(self.max_cycles)
        obs = self._world.reset(seed)
        self.agents = self.possible_agents[:]
        return dict(zip(self.agents, obs)), {a: {} for a in self.agents}

    def step(self, actions: dict):
        # The world checks the actions (one finite float (2,) array per agent, float32 the fast
        # path), steps and builds PettingZoo's five dicts in one native call.
        obs, rewards, terminations, truncations, infos, done = self._world.step_agents(actions)
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self):
        """The current step as an RGB uint8 ``(height, width, 3)`` image (``render_mode="rgb_array"``).

        Landmark ``i`` is drawn in ``agent_i``'s colour with the number ``i``, and the title gives
        ``order`` in the same numbers (``order 2→0→1`` for task 4 of 3 agents).
        """
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: build the env with render_mode='rgb_array'")
            return None
        return self._world.render_rgb()

    def close(self):
        self._world.close()
        self.agents = []

    def world_state(self) -> dict:
        """The physical state: float64 arrays ``px, py, vx, vy`` (agents) and ``lx, ly`` (landmarks)."""
        return self._world.world_state()

    def applied_actions(self) -> np.ndarray:
        """The forces the last step applied, clipped to [-1, 1]: float64 ``(N, 2)``."""
        return self._world.applied_actions()


def parallel_env(**kwargs) -> ChronoParallelEnv:
    """A :class:`ChronoParallelEnv`: ``parallel_env(task=0, n_agents=3, beta=1.0,
    context="none", max_cycles=25, render_mode=None, goal_direction=False)``."""
    return ChronoParallelEnv(**kwargs)


def env(**kwargs):
    """The AEC form of :func:`parallel_env` (PettingZoo's own ``parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(**kwargs))
