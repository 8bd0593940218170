"""BenchMARL's MAPPO and IPPO learn task 4 on chrono's TorchRL env: short, seeded runs of
examples/benchmarl_train.py, checking the team return of the collected episodes rises."""

import pytest

from conftest import load


@pytest.mark.parametrize("algorithm", ["mappo", "ippo"])
def test_benchmarl_raises_the_team_return_on_task_4(algorithm, tmp_path):
    ex = load("benchmarl_train")
    # 12 iterations of one 25-step episode in each of 64 worlds (19,200 env steps).
    curve = ex.train(
        algorithm, frames=19_200, envs=64, eval_every=19_200, eval_episodes=20, seed=0,
        folder=str(tmp_path), log=print,
    )
    train = curve.training
    assert len(train) == 12, train
    first, last = sum(train[:3]) / 3, sum(train[-3:]) / 3
    # The exploring policy starts near random forces (about -100 per episode, 3 agents);
    # these runs rose by 15-25 when written. The bound leaves room for other CPUs.
    assert first < -90, train
    assert last > first + 8, train
    assert len(curve.history) >= 1  # BenchMARL's own evaluation ran on the chrono env
