"""chrono_marl.torchrl.ChronoEnv: TorchRL's spec checks, and its rollouts are vector_env's
episodes (the same observations, rewards and episode ends for the same seed and actions)."""

import numpy as np
import pytest
import torch
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import chrono_marl
from chrono_marl.torchrl import ChronoEnv, benchmarl_task, task_config


def test_specs_pass_torchrl_checks_for_every_observation_option():
    for context in ["none", "inferred", "oracle"]:
        env = ChronoEnv(5, task=4, context=context)
        check_env_specs(env)
        d = chrono_marl.obs_dim(3, context)
        assert env.observation_spec["agents", "observation"].shape == (5, 3, d)
        assert env.full_action_spec["agents", "action"].shape == (5, 3, 2)


def test_rollout_replays_vector_env_across_episode_ends():
    env = ChronoEnv(4, task=4, beta=1.0, seed=3)
    env.set_seed(11)
    td = env.rollout(60, break_when_any_done=False)  # random actions, 2 episode ends
    vec = chrono_marl.vector_env(4, task=4, beta=1.0)
    obs = vec.reset(seed=11)
    np.testing.assert_array_equal(td["agents", "observation"][:, 0].numpy(), obs)
    ends = 0
    for t in range(60):
        obs, rewards, dones = vec.step(np.ascontiguousarray(td["agents", "action"][:, t].numpy()))
        np.testing.assert_array_equal(td["next", "agents", "reward"][:, t, :, 0].numpy(), rewards.astype(np.float32))
        done = bool(dones.all())
        assert bool(td["next", "done"][:, t].all()) == done and bool(td["next", "truncated"][:, t].all()) == done
        assert not td["next", "terminated"][:, t].any()
        last = vec.final_obs if done else obs
        np.testing.assert_array_equal(td["next", "agents", "observation"][:, t].numpy(), last)
        if t + 1 < 60:  # the next step starts from the next episode's first observation
            np.testing.assert_array_equal(td["agents", "observation"][:, t + 1].numpy(), obs)
        ends += done
    assert ends == 2


def test_kept_observations_are_not_rewritten_by_later_steps():
    env = ChronoEnv(3, task=0)
    first = env.reset()
    kept = first["agents", "observation"].clone()
    env.rand_step(first.clone())
    env.rand_step(first.clone())
    assert torch.equal(first["agents", "observation"], kept)


def test_reset_of_some_worlds_only_is_refused():
    env = ChronoEnv(3, task=0)
    env.reset()
    td = env.reset()
    td.set("_reset", torch.tensor([[True], [False], [True]]))
    with pytest.raises(ValueError, match="reset together"):
        env._reset(td)


def test_task_config_refuses_an_unknown_key_naming_it():
    assert task_config({"task": 2})["task"] == 2
    with pytest.raises(ValueError, match="unknown key.*'betta'"):
        task_config({"task": 2, "betta": 1.0})
    with pytest.raises(ValueError, match="'n_agent'"):
        benchmarl_task({"n_agent": 3})


def test_pettingzoo_wrapper_path_still_works():
    env = PettingZooWrapper(chrono_marl.parallel_env(task=4), use_mask=False, categorical_actions=True, seed=0)
    check_env_specs(env)
    td = env.rollout(60, break_when_any_done=False)
    # PettingZoo agents agent_0 ... agent_2 form one group, "agent"
    assert td["next", "agent", "reward"].shape[:2] == (60, 3)
