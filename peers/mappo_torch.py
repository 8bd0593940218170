"""MAPPO in PyTorch on VMAS simple_spread (CPU): the peer chrono-mappo's training throughput is
measured against (benches/mappo_iteration.rs, crates/mappo/examples/mappo_task.rs).

The same settings as chrono-mappo's defaults (crates/mappo/src/config.rs): N = 3 agents; one
Gaussian actor shared by the agents, its input the agent's observation and its one-hot index,
two hidden ReLU layers of 64, a linear mean and a state-independent log-std (init -0.5, output
layer scaled by 0.01); a centralized value on the joint observation, 64-64 ReLU, one head per
agent; --worlds parallel worlds (1,024), rollouts of 25 steps (one episode, VMAS max_steps=25),
GAE (gamma 0.99, lambda 0.95) bootstrapping the truncated episode's final state; 4 epochs of
4 minibatches of world-steps (all agents of a world-step together); clipped surrogate (0.2),
MAPPO's clipped value loss (clip 10, squared error / 2), entropy coefficient 0; advantages
normalized per minibatch; Adam (lr 1e-3, eps 1e-5) for actor and value separately, each
gradient's global norm clipped to 0.5; the learning rate annealed linearly to 0.

VMAS's simple_spread is MPE's spread task (shared coverage reward), not chrono's ordered task,
so only the speed compares, not the returns. torch runs on --threads threads (1: chrono's
learner is single-threaded). Prints the mean training return per --log-every iterations and
one RESULT line: env steps per second and per CPU second (the process's; the honest figure on a
machine shared with other work) end to end (rollout, GAE and updates; one env step = one step of
one world), excluding the first iteration (warm-up).

Usage: python peers/mappo_torch.py [--worlds 1024] [--iterations 20] [--threads 1] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import torch
import torch.nn as nn

from mappo_update import mlp, update

N, STEPS = 3, 25
GAMMA, LAMBDA = 0.99, 0.95
LR, EPS = 1e-3, 1e-5


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--worlds", type=int, default=1024)
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-every", type=int, default=5)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    import vmas

    w = a.worlds
    env = vmas.make_env(
        scenario="simple_spread", num_envs=w, device="cpu", continuous_actions=True, max_steps=STEPS, seed=a.seed, n_agents=N
    )
    u_range = env.agents[0].u_range
    obs = torch.stack(env.reset(), 1)  # [W, N, D]
    d = obs.shape[-1]
    onehot = torch.eye(N).expand(w, N, N)
    actor, value = mlp(d + N, 2), mlp(N * d, N)
    with torch.no_grad():
        actor[-1].weight.mul_(0.01)
        actor[-1].bias.mul_(0.01)
    log_std = nn.Parameter(torch.full((2,), -0.5))
    a_params = list(actor.parameters()) + [log_std]
    a_opt = torch.optim.Adam(a_params, lr=LR, eps=EPS)
    v_opt = torch.optim.Adam(value.parameters(), lr=LR, eps=EPS)
    steps_done, t_start, returns = 0, None, []
    for it in range(a.iterations):
        if it == 1:
            t_start, c_start, steps_done = time.perf_counter(), time.process_time(), 0
        frac = 1.0 - it / a.iterations
        for opt in (a_opt, v_opt):
            opt.param_groups[0]["lr"] = LR * frac
        # Rollout.
        xs, js, acts, logps, rews = [], [], [], [], []
        final_joint = None
        with torch.no_grad():
            ep_ret = torch.zeros(w)
            for t in range(STEPS):
                x = torch.cat([obs, onehot], -1)  # [W, N, D + N]
                mu = actor(x)
                dist = torch.distributions.Normal(mu, log_std.exp())
                act = dist.sample()
                logp = dist.log_prob(act).sum(-1)
                nobs, rew, dones, _ = env.step([act[:, i].clamp(-u_range, u_range) for i in range(N)])
                r = torch.stack(rew, 1)  # [W, N]
                ep_ret += r.sum(1)
                xs.append(x), js.append(obs.reshape(w, N * d)), acts.append(act), logps.append(logp), rews.append(r)
                obs = torch.stack(nobs, 1)
                if bool(dones.all()):
                    final_joint = obs.reshape(w, N * d)
                    obs = torch.stack(env.reset(), 1)
            returns.append(float(ep_ret.mean()))
            x, jo, act, logp_old, rew = map(torch.stack, (xs, js, acts, logps, rews))  # [T, W, ...]
            v_old = value(jo)  # [T, W, N]
            v_next = torch.cat([v_old[1:], value(final_joint).unsqueeze(0)])
            adv = torch.zeros_like(rew)
            carry = torch.zeros(w, N)
            for t in reversed(range(STEPS)):
                delta = rew[t] + GAMMA * v_next[t] - v_old[t]
                carry = delta + GAMMA * LAMBDA * carry
                adv[t] = carry
            ret = adv + v_old
        # Updates on world-steps.
        flat = lambda z: z.reshape(STEPS * w, *z.shape[2:])  # noqa: E731
        x, jo, act, logp_old, adv, ret, v_old = map(flat, (x, jo, act, logp_old, adv, ret, v_old))
        update(actor, log_std, value, a_opt, v_opt, a_params, x, jo, act, logp_old, adv, ret, v_old)
        steps_done += STEPS * w
        if (it + 1) % a.log_every == 0:
            print(f"iteration {it + 1}: mean training team return {returns[-1]:.2f}", flush=True)
    dt, dc = time.perf_counter() - t_start, time.process_time() - c_start
    print(
        f"RESULT torch MAPPO on VMAS simple_spread, {w} worlds, {a.threads} thread: "
        f"{steps_done / dt:,.0f} env steps/s, {steps_done / dc:,.0f} env steps per CPU second "
        f"({steps_done} env steps in {dt:.1f} s, {dc:.1f} CPU s, iterations 2..{a.iterations})"
    )


if __name__ == "__main__":
    main()
