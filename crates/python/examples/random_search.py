"""Train a linear policy on chrono's vector env by augmented random search (Mania et al. 2018,
"Simple random search provides a competitive approach to reinforcement learning", ARS V1-t).

Every agent i acts with its own linear map of its observation, ``a_i = clip(W_i o_i, -1, 1)``.
Each iteration draws K directions in weight space and plays, in one batch of worlds, the
weights moved by +nu and -nu along each of them on the same M episode starts (one world per
direction, sign and start: 2 K M worlds, all stepped together), then moves the weights along
the best directions' return differences.

    python random_search.py            # 300 iterations, 3 s on one idle core

On task 0 (beta 1), evaluated on 100 fixed episodes, it goes from -91.8 (the zero weights) to
-40.6 after 60 iterations and -28.7 after 300 (seed 0). For scale, over 200 episodes of
`chrono rollout --task 0 --seed 1 --episodes 200 --policy zero|random|scripted`: standing still
-95.7, random actions -105.4, chrono's scripted controller -21.9.
"""

from __future__ import annotations

import argparse

import numpy as np

import chrono_marl


def act(weights: np.ndarray, obs: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Per-world, per-agent linear actions: weights (E, N, 2, d), obs (E, N, d) -> out (E, N, 2)."""
    np.einsum("enad,end->ena", weights, obs, out=out)
    return np.clip(out, -1.0, 1.0, out=out)


def episode_returns(vec, weights: np.ndarray, seeds: list[int]) -> np.ndarray:
    """Team return (all agents, all steps) of one episode in every world."""
    obs = vec.reset(seed=seeds)
    actions = np.zeros((vec.num_envs, vec.n_agents, 2), np.float32)
    total = np.zeros(vec.num_envs)
    for _ in range(vec.max_cycles):
        obs, rewards, _ = vec.step(act(weights, obs, actions))
        total += rewards.sum(axis=1)
    return total


def train(
    iterations: int = 300,
    task: int = 0,
    directions: int = 32,
    starts: int = 4,
    top: int = 16,
    nu: float = 0.05,
    step_size: float = 0.05,
    eval_worlds: int = 100,
    seed: int = 0,
    log=print,
) -> list[float]:
    """Run ARS; returns the mean team return of the weights on `eval_worlds` fixed episodes,
    before training and after every 10th iteration."""
    rng = np.random.default_rng(seed)
    k, m = directions, starts
    vec = chrono_marl.vector_env(2 * k * m, task=task)
    evaluator = chrono_marl.vector_env(eval_worlds, task=task)
    n, d = vec.n_agents, vec.obs_dim
    theta = np.zeros((n, 2, d), np.float32)
    # Evaluation episodes: fixed seeds, never used for training (those start at 10**6).
    eval_seeds = list(range(eval_worlds))

    def evaluate() -> float:
        return float(episode_returns(evaluator, np.broadcast_to(theta, (eval_worlds, n, 2, d)), eval_seeds).mean())

    history = [evaluate()]
    log(f"iteration 0: mean team return {history[0]:.2f}")
    for it in range(1, iterations + 1):
        delta = rng.standard_normal((k, n, 2, d)).astype(np.float32)
        # World layout: direction-major, then sign (+, -), then start.
        signs = np.array([1.0, -1.0], np.float32)
        w = theta + nu * signs[None, :, None, None, None, None] * delta[:, None, None]
        w = np.broadcast_to(w, (k, 2, m, n, 2, d)).reshape(2 * k * m, n, 2, d)
        starts_seeds = [10**6 + it * m + j for j in range(m)]
        r = episode_returns(vec, np.ascontiguousarray(w), starts_seeds * (2 * k)).reshape(k, 2, m).mean(axis=2)
        best = np.argsort(-r.max(axis=1))[:top]
        sigma = r[best].std() + 1e-8
        theta += step_size / (top * sigma) * np.einsum("k,knad->nad", r[best, 0] - r[best, 1], delta[best])
        if it % 10 == 0:
            history.append(evaluate())
            log(f"iteration {it}: mean team return {history[-1]:.2f}")
    return history


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, default=300)
    p.add_argument("--task", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    train(a.iterations, task=a.task, seed=a.seed)
