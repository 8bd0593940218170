"""Train BenchMARL's MAPPO or IPPO on a chrono task (its TorchRL env, chrono_marl.torchrl).

    pip install -r crates/python/requirements-clients.txt
    python crates/python/examples/benchmarl_train.py --algorithm mappo     # task 4, N = 3, beta 1
    python crates/python/examples/benchmarl_train.py --algorithm ippo --task 0 --beta 3

The task is ``chrono_marl.torchrl.benchmarl_task`` (task config: task, n_agents, beta, context,
max_cycles); BenchMARL's ``num_envs`` worlds are one batched ``ChronoEnv``. Everything not set
here is BenchMARL's default (its ``base_experiment.yaml``, ``mappo.yaml`` / ``ippo.yaml`` and
``mlp.yaml``). Evaluation every ``--eval-every`` frames (env steps) on the same
``--eval-episodes`` episodes (BenchMARL's static evaluation: worlds reset from the experiment
seed), deterministic actions; the mean team return (all agents, all steps) is printed and,
with ``--csv``, written with the env steps and seconds, beside chrono's scripted controller on
the same episodes.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time

import numpy as np
import torch
from benchmarl.algorithms import IppoConfig, MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.experiment.callback import Callback
from benchmarl.models.mlp import MlpConfig

import chrono_marl
from chrono_marl.torchrl import benchmarl_task


def scripted_return(task: int, n_agents: int, beta: float, episodes: int, seed: int) -> float:
    """chrono's scripted controller on the episodes BenchMARL evaluates on (worlds from ``seed``)."""
    vec = chrono_marl.vector_env(episodes, task=task, n_agents=n_agents, beta=beta)
    ctrl = chrono_marl.ScriptedController(task, n_agents=n_agents, beta=beta)
    obs = vec.reset(seed=seed)
    total = np.zeros(episodes)
    for _ in range(vec.max_cycles):
        obs, rewards, _ = vec.step(np.ascontiguousarray(ctrl.act(obs), dtype=np.float32))
        total += rewards.sum(axis=1)
    return float(total.mean())


class Curve(Callback):
    """Records ``(env steps, seconds, mean team return)`` at every evaluation (``history``) and
    the mean team return of the episodes of every collected batch (``training``: the
    exploring policy's episodes, one per world when a batch is 25 steps of every world)."""

    def __init__(self, log):
        super().__init__()
        self.log, self.history, self.training, self.t0 = log, [], [], time.perf_counter()

    def on_batch_collected(self, batch):
        episodes = max(int(batch.get(("next", "done")).sum()), 1)
        self.training.append(batch.get(("next", "agents", "reward")).sum().item() / episodes)

    def on_evaluation_end(self, rollouts):
        team = torch.stack([r.get(("next", "agents", "reward")).sum() for r in rollouts]).mean().item()
        steps, seconds = self.experiment.total_frames, time.perf_counter() - self.t0
        self.history.append((steps, seconds, team))
        self.log(f"{steps:>9} env steps {seconds:7.1f} s  team return {team:8.2f}")


def train(
    algorithm: str = "mappo",
    frames: int = 3_000_000,
    task: int = 4,
    n_agents: int = 3,
    beta: float = 1.0,
    envs: int = 256,
    lr: float = 3e-4,
    gamma: float = 0.9,
    minibatch_iters: int = 20,
    minibatch_size: int = 1600,
    eval_every: int = 128_000,
    eval_episodes: int = 100,
    seed: int = 0,
    threads: int = 1,
    folder: str | None = None,
    log=print,
) -> Curve:
    """BenchMARL's ``algorithm`` for ``frames`` env steps; returns the :class:`Curve` (its
    ``history`` starts with BenchMARL's evaluation before the first update)."""
    torch.set_num_threads(threads)
    algorithms = {"mappo": MappoConfig, "ippo": IppoConfig}
    if algorithm not in algorithms:
        raise ValueError(f"algorithm: one of {sorted(algorithms)}, got {algorithm!r}")
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_frames = frames
    cfg.on_policy_n_envs_per_worker = envs
    cfg.on_policy_collected_frames_per_batch = envs * 25  # one 25-step episode per world
    cfg.on_policy_n_minibatch_iters = minibatch_iters
    cfg.on_policy_minibatch_size = minibatch_size
    cfg.lr = lr
    cfg.gamma = gamma
    cfg.evaluation_interval = eval_every
    cfg.evaluation_episodes = eval_episodes
    cfg.evaluation_static = True
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    cfg.save_folder = folder or tempfile.mkdtemp(prefix="benchmarl-chrono-")
    curve = Curve(log)
    algo = algorithms[algorithm].get_from_yaml()
    # A Gaussian clipped by the world, as chrono's MAPPO: BenchMARL's default tanh-Gaussian has
    # a deterministic (mode) action that saturated at +-1 and evaluated below random forces.
    algo.use_tanh_normal = False
    exp = Experiment(
        task=benchmarl_task({"task": task, "n_agents": n_agents, "beta": beta}),
        algorithm_config=algo,
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=seed,
        config=cfg,
        callbacks=[curve],
    )
    curve.t0 = time.perf_counter()
    exp.run()
    return curve


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algorithm", default="mappo", choices=["mappo", "ippo"])
    p.add_argument("--frames", type=int, default=3_000_000, help="env steps (world steps)")
    p.add_argument("--task", type=int, default=4)
    p.add_argument("--agents", type=int, default=3)
    p.add_argument("--beta", type=float, default=1.0)
    p.add_argument("--envs", type=int, default=256, help="worlds collected together")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--eval-every", type=int, default=128_000, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--csv", help="write the evaluations here (env_steps, seconds, team_return)")
    a = p.parse_args()
    ref = scripted_return(a.task, a.agents, a.beta, a.eval_episodes, a.seed)
    print(f"scripted controller on the evaluation episodes: {ref:.2f}")
    hist = train(
        a.algorithm, a.frames, a.task, a.agents, a.beta, a.envs, a.lr, a.gamma,
        eval_every=a.eval_every, eval_episodes=a.eval_episodes, seed=a.seed,
    ).history
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["env_steps", "seconds", "team_return", "scripted_return"])
            for steps, seconds, r in hist:
                w.writerow([steps, f"{seconds:.2f}", f"{r:.4f}", f"{ref:.4f}"])


if __name__ == "__main__":
    main()
