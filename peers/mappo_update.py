"""What the two PyTorch MAPPO peers share (peers/mappo_torch.py on VMAS, peers/mappo_chrono_torch.py
on chrono's batched world): the networks' shape and the clipped update, at chrono-mappo's defaults
(crates/mappo/src/config.rs): two hidden ReLU layers of 64; --epochs 4 of 4 minibatches of
world-steps (all agents of a world-step together) in a fresh random order each epoch; the clipped
surrogate (0.2) with advantages normalized per minibatch (population std + 1e-8), entropy
coefficient 0; MAPPO's clipped value loss (clip 10, squared error / 2, the max of clipped and
unclipped); each network's gradient clipped to global norm 0.5 and stepped by its own optimizer.
"""

from __future__ import annotations

import torch
import torch.nn as nn

HIDDEN = 64
CLIP, VALUE_CLIP, ENT, MAX_NORM, EPOCHS, MINIBATCHES = 0.2, 10.0, 0.0, 0.5, 4, 4


def mlp(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, o))


def update(actor, log_std, value, a_opt, v_opt, a_params, x, jo, act, logp_old, adv, ret, v_old) -> None:
    """EPOCHS passes of MINIBATCHES clipped updates of the actor (``a_params``: its weights and
    ``log_std``) and the value over the world-steps of one rollout, each tensor indexed by
    world-step first: actor inputs ``x`` [S, N, d + N], joint observations ``jo``, sampled
    actions ``act``, their log-densities ``logp_old``, advantages ``adv``, returns ``ret`` and old
    values ``v_old`` [S, N]."""
    steps = x.shape[0]
    mb = -(-steps // MINIBATCHES)
    for _ in range(EPOCHS):
        perm = torch.randperm(steps)
        for k in range(0, steps, mb):
            idx = perm[k : k + mb]
            ad = adv[idx]
            ad = (ad - ad.mean()) / (ad.std(unbiased=False) + 1e-8)
            dist = torch.distributions.Normal(actor(x[idx]), log_std.exp())
            ratio = (dist.log_prob(act[idx]).sum(-1) - logp_old[idx]).exp()
            pl = -torch.min(ratio * ad, ratio.clamp(1 - CLIP, 1 + CLIP) * ad).mean() - ENT * dist.entropy().sum(-1).mean()
            a_opt.zero_grad()
            pl.backward()
            nn.utils.clip_grad_norm_(a_params, MAX_NORM)
            a_opt.step()
            v = value(jo[idx])
            vc = v_old[idx] + (v - v_old[idx]).clamp(-VALUE_CLIP, VALUE_CLIP)
            vl = 0.5 * torch.max((v - ret[idx]) ** 2, (vc - ret[idx]) ** 2).mean()
            v_opt.zero_grad()
            vl.backward()
            nn.utils.clip_grad_norm_(value.parameters(), MAX_NORM)
            v_opt.step()
