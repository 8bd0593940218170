"""Stable-Baselines3's PPO learns task 4 on parallel_env through SuperSuit: a short, seeded run
of examples/sb3_ppo.py."""

from conftest import load


def test_sb3_ppo_through_supersuit_raises_the_team_return_on_task_4():
    ex = load("sb3_ppo")
    history = ex.train(env_steps=80_000, eval_every=80_000, seed=0, log=lambda _: None)
    start, end = history[0][2], history[-1][2]
    assert history[-1][0] >= 80_000, history
    # Before training the shared policy stands nearly still (-93.7 on these 100 episodes; random
    # forces score about -102). The full example went from -93.7 to -70.9 in these 80,000 env
    # steps (the docstring); the bound leaves room for other CPUs' floating-point paths.
    assert start < -88, history
    assert end > start + 12, history
