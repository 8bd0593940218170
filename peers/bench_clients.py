"""Env steps per second through the Python RL clients, chrono beside mpe2 and VMAS, side by side
(docs/experiments/how-fast-is-chrono-through-python-rl-clients.md).

An env step is one step of one whole world (N = 3 agents, 25-step episodes, the resets timed
in their share, continuous actions drawn up front from a pool of 16, so the loops time the envs
and the clients):

- ``sb3``: Stable-Baselines3's VecEnv from SuperSuit (``pettingzoo_env_to_vec_env_v1`` +
  ``concat_vec_envs_v1``, parameter sharing: ``worlds * 3`` envs), ``step_async`` +
  ``step_wait``, over chrono's ``parallel_env`` and over mpe2's ``simple_spread_v3``;
- ``pz``: TorchRL's ``PettingZooWrapper`` over one ``parallel_env`` (chrono's, mpe2's), as
  BenchMARL wraps PettingZoo tasks, batched by TorchRL's ``SerialEnv`` to ``--pz-worlds``
  worlds (each world a Python object stepped in turn);
- ``torchrl``: chrono's own batched TorchRL env (``chrono_marl.torchrl.ChronoEnv``) and TorchRL's
  ``VmasEnv`` over VMAS ``simple_spread`` on CPU, both ``--worlds`` worlds in one batch;
  the TorchRL loops are ``step_and_maybe_reset``, what TorchRL's collectors run.

Every engine runs once per round and the rounds repeat (--repeats), so all see the same machine
load; each run lasts at least --seconds. torch runs on one thread. Prints one RESULT line per
engine: median (min..max) env steps/s.

Usage: python peers/bench_clients.py [--worlds 1024] [--pz-worlds 32] [--repeats 3] [--seconds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
import torch

EPISODE = 25
POOL = 16
N = 3


def timed(run_steps, seconds: float) -> float:
    """Calls ``run_steps()`` (one batched step; returns the env steps it did) until ``seconds``
    passed; env steps/s. Every 25th call ends the episodes, so runs of 25 calls or more time the
    resets in their share."""
    run_steps()  # warm-up
    steps, t0 = 0, time.perf_counter()
    while True:
        steps += run_steps()
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return steps / dt


def chrono_pz():
    import chrono_marl

    return chrono_marl.parallel_env(task=4, n_agents=N, beta=1.0, max_cycles=EPISODE)


def mpe2_pz():
    from mpe2 import simple_spread_v3

    return simple_spread_v3.parallel_env(N=N, max_cycles=EPISODE, continuous_actions=True)


def sb3_engine(make_env, worlds: int):
    import supersuit as ss

    venv = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(make_env()), worlds, num_cpus=0, base_class="stable_baselines3"
    )
    venv.venv.reset(seed=0)
    space = venv.action_space
    rng = np.random.default_rng(0)
    pool = [rng.uniform(space.low, space.high, (venv.num_envs, *space.shape)).astype(np.float32) for _ in range(POOL)]

    state = {"t": 0}

    def step():
        venv.step_async(pool[state["t"] % POOL])
        venv.step_wait()
        state["t"] += 1
        return worlds

    return step


def torchrl_loop(env, worlds: int):
    """``step_and_maybe_reset`` with actions from a pool (what TorchRL's collectors call)."""
    td = env.reset()
    torch.manual_seed(0)
    pool = [env.full_action_spec.rand() for _ in range(POOL)]  # uniform in each env's bounds
    state = {"td": td, "t": 0}

    def step():
        state["td"].update(pool[state["t"] % POOL])
        _, state["td"] = env.step_and_maybe_reset(state["td"])
        state["t"] += 1
        return worlds

    return step


def pz_engine(make_env, worlds: int):
    from torchrl.envs import PettingZooWrapper, SerialEnv

    def one():
        return PettingZooWrapper(make_env(), use_mask=False, categorical_actions=True, seed=0)

    env = one() if worlds == 1 else SerialEnv(worlds, one)
    return torchrl_loop(env, worlds)


def chrono_torchrl(worlds: int):
    from chrono_marl.torchrl import ChronoEnv

    return torchrl_loop(ChronoEnv(worlds, task=4, n_agents=N, beta=1.0, max_cycles=EPISODE), worlds)


def vmas_torchrl(worlds: int):
    from torchrl.envs import VmasEnv

    env = VmasEnv(
        "simple_spread", num_envs=worlds, continuous_actions=True, max_steps=EPISODE, device="cpu", seed=0, n_agents=N
    )
    return torchrl_loop(env, worlds)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--worlds", type=int, default=1024)
    p.add_argument("--pz-worlds", type=int, default=32)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seconds", type=float, default=3.0)
    a = p.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")
    engines = {
        f"chrono parallel_env via SB3/SuperSuit, {a.worlds} worlds": lambda: sb3_engine(chrono_pz, a.worlds),
        f"mpe2 simple_spread_v3 via SB3/SuperSuit, {a.worlds} worlds": lambda: sb3_engine(mpe2_pz, a.worlds),
        f"chrono parallel_env via TorchRL PettingZooWrapper, {a.pz_worlds} worlds (SerialEnv)": lambda: pz_engine(
            chrono_pz, a.pz_worlds
        ),
        f"mpe2 simple_spread_v3 via TorchRL PettingZooWrapper, {a.pz_worlds} worlds (SerialEnv)": lambda: pz_engine(
            mpe2_pz, a.pz_worlds
        ),
        f"chrono_marl.torchrl.ChronoEnv, {a.worlds} worlds": lambda: chrono_torchrl(a.worlds),
        f"VMAS simple_spread via TorchRL VmasEnv, {a.worlds} worlds, CPU": lambda: vmas_torchrl(a.worlds),
    }
    built = {name: make() for name, make in engines.items()}
    rates = {name: [] for name in engines}
    for r in range(a.repeats):
        for name, run in built.items():
            rates[name].append(timed(run, a.seconds))
            print(f"round {r + 1} {name}: {rates[name][-1]:,.0f} env steps/s", flush=True)
    for name, rs in rates.items():
        print(f"RESULT {name}: {statistics.median(rs):,.0f} ({min(rs):,.0f}..{max(rs):,.0f}) env steps/s")


if __name__ == "__main__":
    main()
