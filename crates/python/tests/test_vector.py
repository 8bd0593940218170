"""vector_env: shapes, reused arrays, auto-reset with final observations, per-world seeds."""

import threading

import numpy as np

import chrono_marl


def test_shapes_dtypes_and_reused_arrays():
    vec = chrono_marl.vector_env(16, n_agents=4, task=7)
    obs = vec.reset(seed=1)
    assert obs.shape == (16, 4, 22) and obs.dtype == np.float32
    assert vec.single_observation_space.shape == (22,)
    assert vec.single_action_space.shape == (2,)
    acts = np.zeros((16, 4, 2), np.float32)
    o1, r1, d1 = vec.step(acts)
    kept = o1.copy()
    o2, r2, d2 = vec.step(acts)
    assert o2 is o1 and r2 is r1 and d2 is d1 and o1 is obs, "the env's own arrays, rewritten in place"
    assert not np.array_equal(kept, o2), "the second step rewrote the observation array"
    assert r1.shape == (16, 4) and r1.dtype == np.float64
    assert d1.shape == (16, 4) and d1.dtype == np.bool_


def test_auto_reset_and_final_observations():
    vec = chrono_marl.vector_env(32, max_cycles=5)
    vec.reset(seed=4)
    rng = np.random.default_rng(0)
    for step in range(1, 11):
        acts = rng.uniform(-1, 1, (32, 3, 2)).astype(np.float32)
        before = vec.final_obs.copy()
        obs, rewards, dones = vec.step(acts)
        assert dones.all() == (step % 5 == 0) and dones.any() == dones.all(), step
        if dones.all():
            assert vec.t == 0
            fin = vec.final_obs
            assert not np.array_equal(fin, obs), "obs is the next episode's, final_obs the ended one's"
            assert not np.array_equal(fin, before)
            # Velocity (obs features 0, 1) is zero right after a reset, not at an episode's end.
            assert np.all(obs[:, :, :2] == 0) and np.any(fin[:, :, :2] != 0)
        else:
            assert vec.t == step % 5
            assert np.array_equal(vec.final_obs, before)


def test_int_seed_worlds_differ_and_repeat():
    a = chrono_marl.vector_env(4).reset(seed=10).copy()
    b = chrono_marl.vector_env(4).reset(seed=10).copy()
    c = chrono_marl.vector_env(4).reset(seed=11).copy()
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert len({a[e].tobytes() for e in range(4)}) == 4, "each world has its own stream"


def test_seed_list_sets_each_world():
    vec = chrono_marl.vector_env(3)
    obs = vec.reset(seed=[7, 7, 8]).copy()
    assert np.array_equal(obs[0], obs[1]) and not np.array_equal(obs[0], obs[2])
    one = chrono_marl.vector_env(1).reset(seed=[8])
    assert np.array_equal(one[0], obs[2])


def test_steps_from_threads_run_side_by_side():
    """Each env steps in its own thread (the GIL is released inside step) and the results are
    those of the same envs stepped one after the other."""
    def run(out, k):
        vec = chrono_marl.vector_env(256, seed=k)
        vec.reset()
        acts = np.full((256, 3, 2), 0.3, np.float32)
        total = 0.0
        for _ in range(50):
            total += vec.step(acts)[1].sum()
        out[k] = total

    threaded, serial = {}, {}
    threads = [threading.Thread(target=run, args=(threaded, k)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(3):
        run(serial, k)
    assert threaded == serial


def test_every_observation_option_equals_parallel_env_world_by_world():
    # The batched world and the single world step with one implementation: with a context, each
    # world of vector_env is a parallel_env reset from the same stream, through an episode's end.
    for context, goal in [("none", False), ("oracle", False), ("inferred", False), ("none", True), ("inferred", True)]:
        seeds = [21, 22, 23]
        kw = dict(task=5, beta=3.0, context=context, max_cycles=6, goal_direction=goal)
        vec = chrono_marl.vector_env(len(seeds), **kw)
        obs = vec.reset(seed=seeds)
        envs = [chrono_marl.parallel_env(**kw) for _ in seeds]
        assert obs.shape[2] == chrono_marl.obs_dim(3, context, goal) == 17 + 2 * (context != "none") + 2 * goal
        singles = [env.reset(seed=s)[0] for env, s in zip(envs, seeds)]
        assert obs.shape[2] == envs[0].observation_space(envs[0].agents[0]).shape[0]
        rng = np.random.default_rng(5)
        for step in range(9):
            acts = rng.uniform(-1, 1, (len(seeds), 3, 2)).astype(np.float32)
            obs, rewards, dones = vec.step(acts)
            for e, env in enumerate(envs):
                names = env.agents
                o, r, term, trunc, _ = env.step({a: acts[e, i] for i, a in enumerate(names)})
                done = all(trunc.values())
                assert bool(dones[e].all()) == done, (context, step)
                for i, a in enumerate(names):
                    assert rewards[e, i] == r[a], (context, step, e, a)
                    want = o[a]
                    got = vec.final_obs[e, i] if done else obs[e, i]
                    np.testing.assert_array_equal(got, want, err_msg=f"{context} step {step} world {e} {a}")
                if done:
                    singles[e] = env.reset()[0]
                    for i, a in enumerate(env.agents):
                        np.testing.assert_array_equal(obs[e, i], singles[e][a])
