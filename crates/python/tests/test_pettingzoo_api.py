"""PettingZoo's own API and seeding checks on both forms of the env."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test

import chrono_marl

CONFIGS = [
    {},
    {"task": 5, "n_agents": 3, "beta": 3.0, "context": "inferred"},
    {"task": 17, "n_agents": 4, "context": "oracle", "max_cycles": 10},
]


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_parallel_api(kwargs):
    parallel_api_test(chrono_marl.parallel_env(**kwargs), num_cycles=200)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_parallel_seed(kwargs):
    parallel_seed_test(lambda: chrono_marl.parallel_env(**kwargs))


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_aec_api(kwargs):
    api_test(chrono_marl.env(**kwargs), num_cycles=200)


def test_aec_seed():
    seed_test(lambda: chrono_marl.env(task=3))


def test_spaces_describe_the_world():
    env = chrono_marl.parallel_env(n_agents=4, context="inferred")
    assert env.possible_agents == ["agent_0", "agent_1", "agent_2", "agent_3"]
    # 5N + 2 paper features plus the 2 of the context.
    assert env.observation_space("agent_2").shape == (5 * 4 + 2 + 2,)
    assert env.observation_space("agent_2").dtype == np.float32
    space = env.action_space("agent_0")
    assert (space.shape, space.dtype) == ((2,), np.float32)
    assert np.all(space.low == -1.0) and np.all(space.high == 1.0)
    obs, _ = env.reset(seed=3)
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())


def test_episode_ends_by_truncation_after_max_cycles():
    env = chrono_marl.parallel_env(max_cycles=7)
    env.reset(seed=1)
    zero = {a: np.zeros(2, np.float32) for a in env.possible_agents}
    for step in range(1, 8):
        _, rewards, terms, truncs, _ = env.step(zero)
        assert not any(terms.values())
        assert all(truncs.values()) == (step == 7), step
        assert all(isinstance(r, float) for r in rewards.values())
    assert env.agents == []
    # A new max_cycles takes effect at the next reset.
    env.max_cycles = 3
    env.reset()
    for _ in range(3):
        *_, truncs, _ = env.step(zero)
    assert all(truncs.values())
