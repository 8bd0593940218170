"""MAPPO in PyTorch on chrono's batched world (chrono_marl.vector_env): a reference learner
written apart from chrono-mappo (crates/mappo), to check its returns against.

The algorithm of peers/mappo_torch.py, with chrono-mappo's defaults (crates/mappo/src/config.rs,
MappoConfig::default) and configs/mappo.toml's settings: N = 3 agents, beta 1; one Gaussian
actor shared by the agents, its input the agent's observation and its one-hot index, two hidden
ReLU layers of 64, a linear mean (output layer's weights and bias scaled by 0.01) and a
state-independent log-std (init -0.5); a centralized value on the joint observation, 64-64 ReLU,
one head per agent; PyTorch's default Linear init (uniform in +-1/sqrt(fan_in), as chrono-nn's).
256 worlds, rollouts of 25 steps (one episode); GAE (gamma 0.99, lambda 0.95), the truncated
episode bootstrapping from its final observation's value; 4 epochs of 4 minibatches of
world-steps (all agents of a world-step together); clipped surrogate (0.2) on the unclipped
sampled actions' log-densities; clipped value loss (clip 10 in return units, squared error / 2,
the max of clipped and unclipped), entropy coefficient 0; advantages normalized per minibatch
(population std, + 1e-8); Adam (lr 1e-3, betas 0.9 / 0.999, eps 1e-5) for the actor (with its
log-std) and the value separately, each gradient's global norm clipped to 0.5; both learning
rates annealed linearly, factor 1 - iteration / iterations.

--reward own: each agent's advantage from its own reward (chrono's RewardMode::Own, the
default); team: every agent gets the sum of the agents' rewards (RewardMode::Team).

Evaluation: the deterministic actor (the mean action; the world clips it to [-1, 1]) on chrono's
100 evaluation episodes, episode k reset from ChaCha8 stream k of seed 20230916 (EvalConfig's
default), before the first iteration and every --eval-every; the score is the mean over the
episodes of the team return (the sum over agents and the 25 steps). --check-scripted first
scores chrono's scripted controller on those episodes (chrono prints it as "scripted").

Usage: python peers/mappo_chrono_torch.py [--task 3] [--iterations 200] [--seed 0]
       [--reward own|team] [--eval-every 20] [--csv FILE] [--check-scripted]
"""

from __future__ import annotations

import argparse
import csv
import time

import numpy as np
import torch
import torch.nn as nn

import chrono_marl
from mappo_update import mlp, update

N, STEPS, ENVS, BETA = 3, 25, 256, 1.0
GAMMA, LAMBDA = 0.99, 0.95
ACTOR_LR, VALUE_LR, EPS = 1e-3, 1e-3, 1e-5
LOG_STD_INIT, OUT_SCALE = -0.5, 0.01
EVAL_EPISODES, EVAL_SEED = 100, 20230916



class Evaluator:
    """chrono's evaluation episodes: world k of the env resets from stream k of EVAL_SEED."""

    def __init__(self, task: int):
        self.task = task
        self.env = chrono_marl.vector_env(EVAL_EPISODES, task=task, n_agents=N, beta=BETA, seed=EVAL_SEED)
        self.onehot = torch.eye(N).expand(EVAL_EPISODES, N, N)

    def run(self, act) -> float:
        obs = self.env.reset(seed=EVAL_SEED)
        ret = np.zeros(EVAL_EPISODES)
        for _ in range(STEPS):
            a = np.ascontiguousarray(act(obs.copy()), dtype=np.float32)
            obs, r, _ = self.env.step(a)
            ret += r.sum(1)
        return float(ret.mean())

    def actor(self, actor: nn.Module) -> float:
        def act(obs):
            with torch.no_grad():
                return actor(torch.cat([torch.from_numpy(obs), self.onehot], -1)).numpy()

        return self.run(act)

    def scripted(self) -> float:
        ctrl = chrono_marl.ScriptedController(self.task, n_agents=N, beta=BETA)
        return self.run(ctrl.act)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--task", type=int, default=3)
    p.add_argument("--iterations", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reward", choices=["own", "team"], default="own")
    p.add_argument("--eval-every", type=int, default=20)
    p.add_argument("--csv", default=None)
    p.add_argument("--check-scripted", action="store_true")
    a = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(a.seed)
    ev = Evaluator(a.task)
    if a.check_scripted:
        print(f"scripted controller on the evaluation episodes of task {a.task}: {ev.scripted():.2f}", flush=True)

    w = ENVS
    env = chrono_marl.vector_env(w, task=a.task, n_agents=N, beta=BETA, seed=a.seed)
    obs = torch.from_numpy(env.reset(seed=a.seed).copy())  # [W, N, D]
    d = obs.shape[-1]
    onehot = torch.eye(N).expand(w, N, N)
    actor, value = mlp(d + N, 2), mlp(N * d, N)
    with torch.no_grad():
        actor[-1].weight.mul_(OUT_SCALE)
        actor[-1].bias.mul_(OUT_SCALE)
    log_std = nn.Parameter(torch.full((2,), LOG_STD_INIT))
    a_params = list(actor.parameters()) + [log_std]
    a_opt = torch.optim.Adam(a_params, lr=ACTOR_LR, betas=(0.9, 0.999), eps=EPS)
    v_opt = torch.optim.Adam(value.parameters(), lr=VALUE_LR, betas=(0.9, 0.999), eps=EPS)

    rows = []
    out = open(a.csv, "w", newline="") if a.csv else None
    writer = csv.writer(out) if out else None
    if writer:
        writer.writerow(["iteration", "env_steps", "wall_s", "eval_return"])
    env_steps, t0 = 0, time.perf_counter()

    def evaluate(it: int):
        r = ev.actor(actor)
        wall = time.perf_counter() - t0
        rows.append((it, env_steps, wall, r))
        print(f"iteration {it}: env steps {env_steps}, eval return {r:.2f} ({wall:.1f} s)", flush=True)
        if writer:
            writer.writerow([it, env_steps, f"{wall:.2f}", f"{r:.4f}"])
            out.flush()

    evaluate(0)
    for it in range(a.iterations):
        frac = 1.0 - it / a.iterations
        a_opt.param_groups[0]["lr"] = ACTOR_LR * frac
        v_opt.param_groups[0]["lr"] = VALUE_LR * frac
        # Rollout: one episode of every world.
        xs, js, acts, logps, rews = [], [], [], [], []
        final_joint = None
        with torch.no_grad():
            std = log_std.exp()
            for t in range(STEPS):
                x = torch.cat([obs, onehot], -1)  # [W, N, D + N]
                dist = torch.distributions.Normal(actor(x), std)
                act = dist.sample()
                logp = dist.log_prob(act).sum(-1)
                nobs, rew, dones = env.step(np.ascontiguousarray(act.numpy(), dtype=np.float32))
                r = torch.from_numpy(rew.astype(np.float32))  # [W, N]
                if a.reward == "team":
                    r = torch.from_numpy(rew.sum(1).astype(np.float32)).unsqueeze(1).expand(w, N).clone()
                xs.append(x), js.append(obs.reshape(w, N * d)), acts.append(act), logps.append(logp), rews.append(r)
                if bool(dones.all()):
                    assert t == STEPS - 1
                    final_joint = torch.from_numpy(env.final_obs.copy()).reshape(w, N * d)
                obs = torch.from_numpy(nobs.copy())
            env_steps += STEPS * w
            x, jo, act, logp_old, rew = map(torch.stack, (xs, js, acts, logps, rews))  # [T, W, ...]
            v_old = value(jo)  # [T, W, N]
            v_next = torch.cat([v_old[1:], value(final_joint).unsqueeze(0)])
            adv = torch.zeros_like(rew)
            carry = torch.zeros(w, N, dtype=torch.float64)
            for t in reversed(range(STEPS)):
                delta = rew[t].double() + GAMMA * v_next[t].double() - v_old[t].double()
                carry = delta + GAMMA * LAMBDA * carry
                adv[t] = carry.float()
            ret = adv + v_old
        # Updates on world-steps.
        flat = lambda z: z.reshape(STEPS * w, *z.shape[2:])  # noqa: E731
        x, jo, act, logp_old, adv, ret, v_old = map(flat, (x, jo, act, logp_old, adv, ret, v_old))
        update(actor, log_std, value, a_opt, v_opt, a_params, x, jo, act, logp_old, adv, ret, v_old)
        if (it + 1) % a.eval_every == 0 or it + 1 == a.iterations:
            evaluate(it + 1)
    wall = time.perf_counter() - t0
    if out:
        out.close()
    print(
        f"RESULT torch MAPPO on chrono task {a.task}, reward {a.reward}, seed {a.seed}: final eval return "
        f"{rows[-1][3]:.2f} after {a.iterations} iterations, {env_steps} env steps, wall {wall:.1f} s, "
        f"{env_steps / wall:,.0f} env steps/s",
        flush=True,
    )


if __name__ == "__main__":
    main()
