"""Env step throughput through the Python APIs, chrono against its peers, side by side.

- single world through the PettingZoo parallel API: chrono_marl.parallel_env against mpe2
  simple_spread_v3 (N = 3, continuous actions, 25-step episodes, resets timed);
- batched worlds: chrono_marl.vector_env against VMAS simple_spread on CPU (N = 3, 25-step
  episodes, resets timed), at each --worlds.

Actions are drawn up front (a pool of 16 per engine) so the loops time the envs. Every engine
runs once per round and the rounds repeat (--repeats), so all of them see the same machine
load; each run lasts at least --seconds. torch runs on --torch-threads threads (chrono's
envs are single-threaded). Prints one RESULT line per engine: median (min..max) env steps/s,
an env step being one step of one whole world.

Usage: python peers/bench_envs.py [--worlds 1024 4096] [--repeats 3] [--seconds 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

EPISODE = 25
POOL = 16


def timed(step_episode, seconds: float) -> float:
    """Whole episodes until `seconds` passed; returns episodes/s."""
    step_episode()  # warm-up
    episodes, t0 = 0, time.perf_counter()
    while True:
        step_episode()
        episodes += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return episodes / dt


def chrono_parallel():
    import chrono_marl

    env = chrono_marl.parallel_env(task=0, max_cycles=EPISODE)
    rng = np.random.default_rng(0)
    pool = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.possible_agents} for _ in range(POOL)]
    env.reset(seed=0)

    def episode():
        env.reset()
        for t in range(EPISODE):
            env.step(pool[t % POOL])

    return episode, 1


def mpe2_parallel():
    from mpe2 import simple_spread_v3

    env = simple_spread_v3.parallel_env(N=3, max_cycles=EPISODE, continuous_actions=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [
        {a: rng.uniform(0, 1, env.action_space(a).shape).astype(np.float32) for a in env.possible_agents}
        for _ in range(POOL)
    ]

    def episode():
        env.reset()
        for t in range(EPISODE):
            env.step(pool[t % POOL])

    return episode, 1


def chrono_vector(worlds: int):
    import chrono_marl

    env = chrono_marl.vector_env(worlds, task=0, max_cycles=EPISODE)
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-1, 1, (worlds, 3, 2)).astype(np.float32) for _ in range(POOL)]
    env.reset(seed=0)

    def episode():
        # Auto-reset: the 25th step resets every world.
        for t in range(EPISODE):
            env.step(pool[t % POOL])

    return episode, worlds


def vmas_batch(worlds: int):
    import vmas

    env = vmas.make_env(
        scenario="simple_spread",
        num_envs=worlds,
        device="cpu",
        continuous_actions=True,
        max_steps=EPISODE,
        seed=0,
        n_agents=3,
    )
    g = torch.Generator().manual_seed(0)
    pool = [
        [(torch.rand((worlds, env.get_agent_action_size(a)), generator=g) * 2 - 1) * a.u_range for a in env.agents]
        for _ in range(POOL)
    ]
    env.reset()

    def episode():
        for t in range(EPISODE):
            _, _, dones, _ = env.step(pool[t % POOL])
        assert bool(dones.all()), "every VMAS world is done after max_steps"
        env.reset()

    return episode, worlds


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--torch-threads", type=int, default=1)
    a = p.parse_args()
    torch.set_num_threads(a.torch_threads)
    engines = {"chrono_marl parallel_env": chrono_parallel(), "mpe2 simple_spread_v3 parallel": mpe2_parallel()}
    for w in a.worlds:
        engines[f"chrono_marl vector_env {w}"] = chrono_vector(w)
        engines[f"vmas simple_spread {w} (torch {a.torch_threads} thread)"] = vmas_batch(w)
    rates = {k: [] for k in engines}
    for r in range(a.repeats):
        for name, (episode, worlds) in engines.items():
            rates[name].append(timed(episode, a.seconds) * EPISODE * worlds)
    for name, v in rates.items():
        print(f"RESULT {name}: {statistics.median(v):,.0f} env-steps/s ({min(v):,.0f}..{max(v):,.0f}, {a.repeats} runs)")
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"RATIO parallel_env / mpe2: {med['chrono_marl parallel_env'] / med['mpe2 simple_spread_v3 parallel']:.1f}x")
    for w in a.worlds:
        vm = med[f"vmas simple_spread {w} (torch {a.torch_threads} thread)"]
        print(f"RATIO vector_env / vmas at {w} worlds: {med[f'chrono_marl vector_env {w}'] / vm:.1f}x")


if __name__ == "__main__":
    main()
