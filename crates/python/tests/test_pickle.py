"""Envs pickle and copy: a copy continues bit for bit as the original would, through episode
ends and unseeded resets; a state from another version or a damaged one is a ValueError."""

import copy
import pickle

import numpy as np
import pytest

import chrono_marl
from chrono_marl._core import VectorWorld, World


def run_parallel(env, rng, steps):
    """`steps` steps of random actions (resetting without a seed at episode ends): the
    observations and rewards, in order."""
    out = []
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
            out.append([obs[a].copy() for a in sorted(obs)])
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        out.append([obs[a].copy() for a in sorted(obs)] + [rew[a] for a in sorted(rew)])
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("copier", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy])
@pytest.mark.parametrize("context, goal", [("none", False), ("inferred", False), ("inferred", True)])
def test_a_copied_parallel_env_continues_as_the_original(copier, context, goal):
    env = chrono_marl.parallel_env(
        task=5, beta=3.0, context=context, max_cycles=6, render_mode="rgb_array", goal_direction=goal
    )
    env.reset(seed=13)
    run_parallel(env, np.random.default_rng(0), 4)
    twin = copier(env)
    assert twin.agents == env.agents and twin is not env
    assert twin.observation_space("agent_0").shape == env.observation_space("agent_0").shape
    np.testing.assert_array_equal(twin.render(), env.render())
    a = run_parallel(env, np.random.default_rng(1), 20)
    b = run_parallel(twin, np.random.default_rng(1), 20)
    assert_same(a, b)
    np.testing.assert_array_equal(twin.render(), env.render())


def test_the_aec_env_and_a_fresh_env_copy():
    aec = chrono_marl.env(task=2, max_cycles=4)
    aec.reset(seed=3)
    twin = copy.deepcopy(aec)
    for e in (aec, twin):
        for _ in range(7):
            e.step(np.full(2, 0.3, np.float32) if not (e.terminations[e.agent_selection] or e.truncations[e.agent_selection]) else None)
    np.testing.assert_array_equal(aec.observe(aec.agent_selection), twin.observe(twin.agent_selection))
    fresh = chrono_marl.parallel_env(task=1)
    assert pickle.loads(pickle.dumps(fresh)).reset(seed=2)[0]["agent_0"].tolist() == fresh.reset(seed=2)[0]["agent_0"].tolist()


@pytest.mark.parametrize("context, goal", [("none", False), ("oracle", False), ("none", True)])
def test_a_copied_vector_env_continues_as_the_original(context, goal):
    vec = chrono_marl.vector_env(5, task=4, beta=3.0, context=context, max_cycles=5, seed=7, goal_direction=goal)
    vec.reset()
    rng = np.random.default_rng(2)
    for _ in range(3):
        vec.step(rng.uniform(-1, 1, (5, 3, 2)).astype(np.float32))
    twin = pickle.loads(pickle.dumps(vec))
    np.testing.assert_array_equal(twin._world.step(np.zeros((5, 3, 2), np.float32))[0], vec._world.step(np.zeros((5, 3, 2), np.float32))[0])
    for _ in range(12):
        acts = rng.uniform(-1, 1, (5, 3, 2)).astype(np.float32)
        o1, r1, d1 = (x.copy() for x in vec.step(acts))
        o2, r2, d2 = twin.step(acts)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_array_equal(vec.final_obs, twin.final_obs)
    np.testing.assert_array_equal(vec.reset(), twin.reset())


def test_a_state_of_another_version_or_a_damaged_one_is_a_value_error():
    env = chrono_marl.parallel_env(task=0)
    env.reset(seed=1)
    w = env._world
    state = w.__getstate__()
    other = World(*w.__getnewargs__())
    with pytest.raises(ValueError, match="pickle and unpickle with the same chrono_marl version"):
        other.__setstate__(state.replace(chrono_marl.__version__.encode(), b"0.0.1"))
    with pytest.raises(ValueError, match="cannot unpickle"):
        other.__setstate__(state[:-5])
    with pytest.raises(ValueError, match="cannot unpickle"):
        World(0, 4, 1.0, "none", 25, False).__setstate__(state)
    vw = VectorWorld(3, 0, 3, 1.0, "none", 25, 0)
    with pytest.raises(ValueError, match="cannot unpickle"):
        VectorWorld(4, 0, 3, 1.0, "none", 25, 0).__setstate__(vw.__getstate__())


def test_supersuit_concatenates_copies_of_the_env():
    # SuperSuit's way to train Stable-Baselines3 on a PettingZoo env copies the env by pickling
    # it: each copy then steps as a world of its own.
    import supersuit as ss

    vec = ss.pettingzoo_env_to_vec_env_v1(chrono_marl.parallel_env(task=4, max_cycles=5))
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="gymnasium")
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (6, 17)
    rewards = []
    for _ in range(12):
        obs, r, term, trunc, _ = vec.step(np.full((6, 2), 0.2, np.float32))
        rewards.append(r.copy())
    assert np.isfinite(np.array(rewards)).all() and obs.shape == (6, 17)
