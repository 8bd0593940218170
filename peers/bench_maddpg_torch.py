"""One MADDPG update of all agents in PyTorch on CPU, with chrono's sizes and math, for
comparison with `cargo bench -p chrono-maddpg --bench maddpg_update` (benches/maddpg_update.rs).

chrono's defaults (crates/maddpg/src/config.rs): N = 3 agents, observation 17 (5N + 2), actions
2, two hidden ReLU layers of 64 per actor and per centralized critic (input: all observations
and all actions), tanh actions, Adam (lr 1e-2, betas 0.9/0.999, eps 1e-8), gradient norm
clipped to 0.5, actor loss -Q + 1e-3 mean(pre_tanh^2), gamma 0.95, no terminal mask, soft
targets with tau 0.01. One update = for every agent a critic step on (Q - y)^2 with
y = r + gamma Q'(x', mu'(o')), then an actor step through the updated critic, then the soft
target update of all networks. Random batches (4 in rotation), as the Rust bench.

Usage: python peers/bench_maddpg_torch.py [--batch 256 1024] [--updates 200] [--threads 1]
Prints one RESULT line per batch size: median ms per update over --repeats timings.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch
import torch.nn as nn

N, OBS, ACT, HIDDEN = 3, 17, 2, 64
GAMMA, TAU, LR, CLIP, ACTION_REG = 0.95, 0.01, 1e-2, 0.5, 1e-3


def mlp(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, o))


class Agent:
    def __init__(self):
        self.actor, self.critic = mlp(OBS, ACT), mlp(N * (OBS + ACT), 1)
        self.actor_t, self.critic_t = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        adam = dict(lr=LR, betas=(0.9, 0.999), eps=1e-8)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), **adam)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), **adam)


def update(agents, obs, act, rew, nobs):
    """obs, nobs: (B, N, OBS); act: (B, N, ACT); rew: (B, N)."""
    b = obs.shape[0]
    with torch.no_grad():
        next_act = torch.stack([torch.tanh(ag.actor_t(nobs[:, j])) for j, ag in enumerate(agents)], 1)
        x_next = torch.cat([nobs.reshape(b, -1), next_act.reshape(b, -1)], 1)
    x = torch.cat([obs.reshape(b, -1), act.reshape(b, -1)], 1)
    for i, ag in enumerate(agents):
        with torch.no_grad():
            y = rew[:, i : i + 1] + GAMMA * ag.critic_t(x_next)
        loss = ((ag.critic(x) - y) ** 2).mean()
        ag.critic_opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(ag.critic.parameters(), CLIP)
        ag.critic_opt.step()
    for i, ag in enumerate(agents):
        pre = ag.actor(obs[:, i])
        joint = act.clone()
        joint[:, i] = torch.tanh(pre)
        q = ag.critic(torch.cat([obs.reshape(b, -1), joint.reshape(b, -1)], 1))
        loss = -q.mean() + ACTION_REG * (pre**2).mean()
        ag.actor_opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(ag.actor.parameters(), CLIP)
        ag.actor_opt.step()
    with torch.no_grad():
        for ag in agents:
            for net, tgt in ((ag.actor, ag.actor_t), (ag.critic, ag.critic_t)):
                for p, t in zip(net.parameters(), tgt.parameters()):
                    t.mul_(1 - TAU).add_(p, alpha=TAU)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, nargs="+", default=[256, 1024])
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    for b in a.batch:
        agents = [Agent() for _ in range(N)]
        g = torch.Generator().manual_seed(b)
        batches = [
            (
                torch.rand((b, N, OBS), generator=g) * 2 - 1,
                torch.rand((b, N, ACT), generator=g) * 2 - 1,
                -torch.rand((b, N), generator=g),
                torch.rand((b, N, OBS), generator=g) * 2 - 1,
            )
            for _ in range(4)
        ]
        for k in range(10):
            update(agents, *batches[k % 4])
        ms = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            for k in range(a.updates):
                update(agents, *batches[k % 4])
            ms.append((time.perf_counter() - t0) / a.updates * 1e3)
        print(
            f"RESULT torch MADDPG update N={N} obs={OBS} batch={b} ({a.threads} thread): "
            f"{statistics.median(ms):.2f} ms ({min(ms):.2f}..{max(ms):.2f}, {a.repeats} x {a.updates} updates)"
        )


if __name__ == "__main__":
    main()
