"""BenchMARL's MAPPO and IPPO learn task 4 on chrono's TorchRL env: short, seeded runs of
examples/benchmarl_train.py, checking the team return of the collected episodes rises."""

import pytest

from conftest import load


@pytest.mark.parametrize("algorithm", ["mappo", "ippo"])
def test_benchmarl_raises_the_team_return_on_task_4(algorithm, tmp_path):
    ex = load("benchmarl_train")
    # 12 iterations of one 25-step episode in each of 128 worlds (38,400 env steps).
    curve = ex.train(
        algorithm, frames=38_400, envs=128, eval_every=38_400, eval_episodes=20, seed=0,
        folder=str(tmp_path), log=print,
    )
    train = curve.training
    assert len(train) == 12, train
    first, last = sum(train[:3]) / 3, sum(train[-3:]) / 3
    # The exploring policy starts near random forces (about -100 per episode, 3 agents). With
    # these settings MAPPO rose from -105.0 (first 3 batches) to -80.7 (last 3) and IPPO from
    # -105.0 to -80.0 when written; with 64 worlds MAPPO rose by only 8.9, in the noise of
    # single batches. The bound leaves room for other CPUs' floating-point paths.
    assert first < -95, train
    assert last > first + 12, train
    assert len(curve.history) >= 1  # BenchMARL's own evaluation ran on the chrono env
