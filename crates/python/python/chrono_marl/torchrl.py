"""chrono's batched world as a TorchRL environment, and its task class for BenchMARL.

- :class:`ChronoEnv` -- a TorchRL ``EnvBase`` over :func:`chrono_marl.vector_env`: batch size
  ``(num_envs,)``, one agent group (``"agents"``, all N agents stacked), as TorchRL's
  ``VmasEnv`` lays out its batched worlds. Keys: ``("agents", "observation")`` float32
  ``(E, N, obs_dim)``, ``("agents", "action")`` float32 ``(E, N, 2)`` in [-1, 1],
  ``("agents", "reward")`` float32 ``(E, N, 1)``, and ``done``, ``terminated``,
  ``truncated`` bool ``(E, 1)`` (episodes end by truncation after ``max_cycles`` steps, all
  worlds together; nothing terminates, so learners bootstrap from the last observation).
- :func:`benchmarl_task` -- a BenchMARL ``TaskClass`` for chrono's tasks, with ``task``,
  ``n_agents``, ``beta``, ``context`` and ``max_cycles`` as its task config.

Needs torch, tensordict and torchrl (and benchmarl for :func:`benchmarl_task`); importing this
module without them raises ``ImportError`` saying what to install.

Memory: the actions go to the world as a numpy view of the action tensor (no copy when it is
a contiguous float32 CPU tensor, as policies give it). The world rewrites its observation array
in place at every step while TorchRL keeps every step's tensordict, so each step makes one
tensor of the observations from that array (``torch.from_numpy(...).clone()``, one memcpy of
``E * N * obs_dim`` floats) and one float32 tensor of the float64 rewards.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as e:  # pragma: no cover - exercised in an env without torch
    raise ImportError(
        f"chrono_marl.torchrl needs torch, tensordict and torchrl ({e}); install them with "
        "`pip install -r crates/python/requirements-clients.txt` (the pinned versions it is "
        "tested with) or `pip install torch torchrl`"
    ) from e

from .vector import VectorEnv

GROUP = "agents"

# tensordict's constructor without its per-entry checks (shapes, devices, keys), which the
# tensors built here pass by construction: at 1,024 worlds the checks were a fifth of a step
# (docs/experiments/how-fast-is-chrono-through-python-rl-clients.md). `_new_unsafe` is
# tensordict's own fast path, used inside tensordict and TorchRL; the public constructor where
# a version lacks it.
_tensordict = getattr(TensorDict, "_new_unsafe", TensorDict)


class ChronoEnv(EnvBase):
    """``num_envs`` chrono worlds of one task as one batched TorchRL env (see the module doc).

    ``ChronoEnv(num_envs, task=0, n_agents=3, beta=1.0, context="none", max_cycles=25,
    seed=0, goal_direction=False)``: the arguments of :func:`chrono_marl.vector_env`. ``set_seed(s)`` makes the next
    ``reset`` reseed the worlds (world ``e`` from ChaCha8 stream ``e`` of ``s``, as
    ``vector_env.reset(seed=s)``). All worlds share one clock: a reset asked for only some of
    them (``_reset`` partly true) is a ``ValueError``; after the step that ends an episode,
    ``reset`` returns the next episode's first observations the world already drew.
    """

    batch_locked = True

    def __init__(
        self,
        num_envs: int,
        task: int = 0,
        n_agents: int = 3,
        beta: float = 1.0,
        context: str = "none",
        max_cycles: int = 25,
        seed: int = 0,
        device="cpu",
        goal_direction: bool = False,
    ):
        if torch.device(device).type != "cpu":
            raise ValueError(f"device: chrono's worlds step on the CPU, got {device!r}")
        super().__init__(device="cpu", batch_size=torch.Size([num_envs]))
        self._vec = VectorEnv(
            num_envs,
            task=task,
            n_agents=n_agents,
            beta=beta,
            context=context,
            max_cycles=max_cycles,
            seed=seed,
            goal_direction=goal_direction,
        )
        self.num_envs, self.n_agents, self.max_cycles = num_envs, n_agents, max_cycles
        self.task, self.beta, self.context = task, beta, context
        self.agent_names = [f"agent_{i}" for i in range(n_agents)]
        self.group_map = {GROUP: list(self.agent_names)}
        e, n, d = num_envs, n_agents, self._vec.obs_dim
        self.full_observation_spec = Composite(
            {GROUP: Composite({"observation": Unbounded((e, n, d), dtype=torch.float32)}, shape=(e, n))},
            shape=(e,),
        )
        self.full_action_spec = Composite(
            {GROUP: Composite({"action": Bounded(-1.0, 1.0, (e, n, 2), dtype=torch.float32)}, shape=(e, n))},
            shape=(e,),
        )
        self.full_reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((e, n, 1), dtype=torch.float32)}, shape=(e, n))},
            shape=(e,),
        )
        self.full_done_spec = Composite(
            {k: Categorical(2, (e, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")},
            shape=(e,),
        )
        self._seed = seed
        self._reseed = True  # the first reset seeds
        self._next_first = None  # the next episode's first observations, after an episode's end

    def _out(self, observation: torch.Tensor, reward: torch.Tensor | None, done: bool) -> TensorDictBase:
        e, n = self.num_envs, self.n_agents
        agents = {"observation": observation}
        if reward is not None:
            agents["reward"] = reward
        flag = torch.full((e, 1), done, dtype=torch.bool)
        # On the env's device already, so EnvBase.step's move to it is a no-op. The tensors are
        # made here with the shapes, dtype and device of the specs, so the checks of the public
        # constructor are skipped where tensordict offers it (`_new_unsafe`).
        return _tensordict(
            {
                GROUP: _tensordict(agents, batch_size=(e, n), device=self.device),
                "done": flag,
                "terminated": torch.zeros((e, 1), dtype=torch.bool),
                "truncated": flag.clone(),
            },
            batch_size=(e,),
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset")
            if not bool(mask.all()):
                raise ValueError(
                    "_reset: chrono's worlds share one clock and reset together; got a reset "
                    f"for {int(mask.sum())} of {mask.numel()} worlds"
                )
        if self._next_first is not None and not self._reseed:
            obs, self._next_first = self._next_first, None
        else:
            obs = torch.from_numpy(self._vec.reset(seed=self._seed if self._reseed else None)).clone()
            self._reseed, self._next_first = False, None
        return self._out(obs, None, False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action"))
        if action.dtype != torch.float32 or not action.is_contiguous() or action.device.type != "cpu":
            action = action.to("cpu", torch.float32).contiguous()
        obs, rewards, dones = self._vec.step(action.detach().numpy())
        done = bool(dones[0, 0])
        if done:
            # auto-reset: `obs` already holds the next episode's start, kept for reset()
            self._next_first = torch.from_numpy(obs).clone()
            observation = torch.from_numpy(self._vec.final_obs).clone()
        else:
            observation = torch.from_numpy(obs).clone()
        reward = torch.from_numpy(rewards).to(torch.float32).unsqueeze(-1)
        return self._out(observation, reward, done)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._seed, self._reseed = int(seed), True

    def close(self, *, raise_if_closed: bool = True):
        self._vec.close()
        super().close(raise_if_closed=raise_if_closed)


@dataclass
class ChronoTaskConfig:
    """BenchMARL task config of a chrono task: the arguments of :func:`chrono_marl.vector_env`."""

    task: int = 4
    n_agents: int = 3
    beta: float = 1.0
    context: str = "none"
    max_cycles: int = 25
    goal_direction: bool = False


def task_config(config: dict | None = None) -> dict:
    """``config`` checked against :class:`ChronoTaskConfig` and completed with its defaults; a
    key it does not know is a ``ValueError`` naming it."""
    config = dict(config or {})
    known = {f.name for f in fields(ChronoTaskConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise ValueError(f"chrono task config: unknown key(s) {unknown}; known: {sorted(known)}")
    return ChronoTaskConfig(**config).__dict__


try:
    from benchmarl.environments.common import TaskClass as _TaskClass
except ImportError as _e:  # benchmarl is optional: ChronoEnv works without it
    _TaskClass, _benchmarl_missing = None, _e


if _TaskClass is not None:

    class ChronoTask(_TaskClass):
        """BenchMARL's view of a chrono task (:func:`benchmarl_task` makes one): continuous
        actions only, BenchMARL's ``num_envs`` worlds as one :class:`ChronoEnv` (its batch)."""

        def __init__(self, name: str, config: dict | None):
            super().__init__(name, task_config(config))

        def get_env_fun(self, num_envs, continuous_actions, seed, device):
            if not continuous_actions:
                raise ValueError("chrono's actions are continuous forces: prefer_continuous_actions=True")
            cfg = dict(self.config)
            return lambda: ChronoEnv(num_envs, seed=0 if seed is None else int(seed), device=device, **cfg)

        def supports_continuous_actions(self) -> bool:
            return True

        def supports_discrete_actions(self) -> bool:
            return False

        def has_render(self, env) -> bool:
            return False

        def max_steps(self, env) -> int:
            return self.config["max_cycles"]

        def group_map(self, env):
            return env.group_map

        def state_spec(self, env):
            return None

        def action_mask_spec(self, env):
            return None

        def observation_spec(self, env):
            return env.full_observation_spec_unbatched.clone()

        def info_spec(self, env):
            return None

        def action_spec(self, env):
            return env.full_action_spec_unbatched

        @staticmethod
        def env_name() -> str:
            return "chrono"


def benchmarl_task(config: dict | None = None):
    """A BenchMARL ``TaskClass`` (:class:`ChronoTask`) for a chrono task, ``config`` being its
    task config (:class:`ChronoTaskConfig`: ``task``, ``n_agents``, ``beta``, ``context``,
    ``max_cycles``; an unknown key is a ``ValueError``). Pass it as BenchMARL's
    ``Experiment(task=benchmarl_task({"task": 4}), ...)``. Needs benchmarl."""
    if _TaskClass is None:
        raise ImportError(
            f"chrono_marl.torchrl.benchmarl_task needs benchmarl ({_benchmarl_missing}); "
            "`pip install -r crates/python/requirements-clients.txt`"
        )
    cfg = task_config(config)
    return ChronoTask(name=f"task_{cfg['task']}", config=cfg)
