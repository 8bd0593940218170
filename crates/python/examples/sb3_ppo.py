"""Train Stable-Baselines3's PPO on chrono's parallel_env through SuperSuit, with parameter
sharing: every agent acts with one shared policy, as one env of SB3's vector env.

    pip install -r crates/python/requirements-clients.txt
    python crates/python/examples/sb3_ppo.py                 # task 4, N = 3, beta 1

SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns the N agents of one ``parallel_env`` into N
envs of a vector env and ``concat_vec_envs_v1`` joins copies of it (the copies are pickled
envs), so SB3 sees ``worlds * N`` envs of one agent's observation and action. The policy is
evaluated on the same fixed episodes (``vector_env`` worlds reset from the seed ``EVAL_SEED``)
before training and after every ``--eval-every`` env steps, deterministic actions, as the
mean team return (all agents, all 25 steps).

Measured (seed 0, one torch thread, 2-core AMD EPYC shared with other builds, 2026-12-22):
the team return goes from -93.7 before training to -70.9 after 80,000 env steps (64 s) and
stays there, -75.0 after 400,000 (307 s; `python crates/python/examples/sb3_ppo.py`). For scale,
on `chrono rollout --task 4` episodes standing still scores about -94, random forces -102,
chrono's scripted controller -22.6 and chrono's own MAPPO -24.7 (docs/experiments/
how-fast-does-mappo-train.md). SB3 treats SuperSuit's truncation as a termination (SuperSuit
passes no final observation), hence the short discount (gamma 0.9): with gamma 0.99 the return
fell below the start in the first 60,000 env steps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import supersuit as ss
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed

import chrono_marl

EVAL_SEED = 20_230_916


def make_vec_env(worlds: int, task: int, n_agents: int, beta: float):
    """SB3's vector env over ``worlds`` copies of ``parallel_env``: ``worlds * n_agents`` envs."""
    env = chrono_marl.parallel_env(task=task, n_agents=n_agents, beta=beta)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(vec, worlds, num_cpus=0, base_class="stable_baselines3")


def team_return(model: PPO, task: int, n_agents: int, beta: float, episodes: int) -> float:
    """Mean team return of the deterministic shared policy on ``episodes`` fixed episodes."""
    vec = chrono_marl.vector_env(episodes, task=task, n_agents=n_agents, beta=beta)
    obs = vec.reset(seed=EVAL_SEED)
    total = np.zeros(episodes)
    for _ in range(vec.max_cycles):
        flat, _ = model.predict(obs.reshape(-1, vec.obs_dim), deterministic=True)
        act = np.ascontiguousarray(flat.reshape(episodes, n_agents, 2), dtype=np.float32)
        obs, rewards, _ = vec.step(act)
        total += rewards.sum(axis=1)
    return float(total.mean())


class Evaluate(BaseCallback):
    """Records ``(env steps, seconds, team return)`` every ``every`` env steps (world steps)."""

    def __init__(self, every: int, evaluate, n_agents: int, log):
        super().__init__()
        self.every, self.evaluate, self.n_agents, self.log = every, evaluate, n_agents, log
        self.history: list[tuple[int, float, float]] = []
        self.t0 = time.perf_counter()
        self.next = every

    def record(self, steps: int, model=None):
        seconds = time.perf_counter() - self.t0
        r = self.evaluate(model or self.model)
        self.history.append((steps, seconds, r))
        self.log(f"{steps:>9} env steps {seconds:7.1f} s  team return {r:8.2f}")

    def _on_step(self) -> bool:
        steps = self.num_timesteps // self.n_agents
        if steps >= self.next:
            self.record(steps)
            self.next += self.every
        return True


def train(
    env_steps: int = 400_000,
    task: int = 4,
    n_agents: int = 3,
    beta: float = 1.0,
    worlds: int = 32,
    n_steps: int = 25,
    batch_size: int = 800,
    n_epochs: int = 5,
    learning_rate: float = 3e-4,
    gamma: float = 0.9,
    eval_every: int = 40_000,
    eval_episodes: int = 100,
    seed: int = 0,
    threads: int = 1,
    policy_kwargs: dict | None = None,
    log=print,
) -> list[tuple[int, float, float]]:
    """PPO for ``env_steps`` world steps (each of N agent steps); returns the evaluations
    ``(env steps, seconds, mean team return)``, the first before training."""
    torch.set_num_threads(threads)
    venv = make_vec_env(worlds, task, n_agents, beta)
    # SuperSuit's SB3 wrapper has no working seed() (its ConcatVecEnv has none, so PPO(seed=...)
    # fails): seed torch and numpy here and the worlds through the ConcatVecEnv, copy i from
    # seed + i (the copies are pickles of one env; later resets go on with each one's stream).
    set_random_seed(seed)
    venv.venv.reset(seed=seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=batch_size,
        n_epochs=n_epochs,
        learning_rate=learning_rate,
        gamma=gamma,
        gae_lambda=0.95,
        ent_coef=0.0,
        policy_kwargs=policy_kwargs,
        device="cpu",
        verbose=0,
    )
    cb = Evaluate(eval_every, lambda m: team_return(m, task, n_agents, beta, eval_episodes), n_agents, log)
    cb.record(0, model)
    cb.t0 = time.perf_counter()
    model.learn(total_timesteps=env_steps * n_agents, callback=cb)
    venv.close()
    return cb.history


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-steps", type=int, default=400_000, help="world steps (each is N agent steps)")
    p.add_argument("--task", type=int, default=4)
    p.add_argument("--agents", type=int, default=3)
    p.add_argument("--beta", type=float, default=1.0)
    p.add_argument("--worlds", type=int, default=32, help="parallel_env copies (worlds * N SB3 envs)")
    p.add_argument("--eval-every", type=int, default=40_000, help="env steps between evaluations")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    train(a.env_steps, a.task, a.agents, a.beta, a.worlds, eval_every=a.eval_every, seed=a.seed)


if __name__ == "__main__":
    main()
