"""A Python episode equals `chrono rollout` with the same seed and actions, bit for bit.

`chrono rollout` writes every float in its shortest exact form, so `float()` of a field is the
simulator's f64 exactly. The common action source is chrono's scripted controller, which both
sides run on the observations they see: any difference in an observation would change the
actions and show up in the positions.
"""

import csv
import subprocess

import numpy as np
import pytest

import chrono_marl

CASES = [
    # (task, agents, beta, context, policy, seed, episodes)
    (4, 3, 3.0, "none", "scripted", 7, 2),
    (1, 4, 1.0, "none", "scripted", 11, 1),
    (5, 3, 3.0, "inferred", "scripted-inferred", 3, 2),
]


def rollout(chrono_bin, tmp_path, task, n, beta, context, policy, seed, episodes):
    out = tmp_path / "trace.csv"
    cmd = [str(chrono_bin), "rollout", "--task", str(task), "--agents", str(n), "--beta", str(beta)]
    cmd += ["--context", context, "--policy", policy, "--seed", str(seed), "--episodes", str(episodes)]
    subprocess.run(cmd + ["--out", str(out)], check=True, capture_output=True)
    with open(out) as f:
        return list(csv.DictReader(f))


def controller(task, n, beta, context, policy):
    return chrono_marl.ScriptedController(
        task, n_agents=n, beta=beta, context=context, reads_context=policy == "scripted-inferred"
    )


@pytest.mark.parametrize("task,n,beta,context,policy,seed,episodes", CASES)
def test_parallel_env_replays_chrono_rollout(chrono_bin, tmp_path, task, n, beta, context, policy, seed, episodes):
    rows = iter(rollout(chrono_bin, tmp_path, task, n, beta, context, policy, seed, episodes))
    env = chrono_marl.parallel_env(task=task, n_agents=n, beta=beta, context=context)
    ctrl = controller(task, n, beta, context, policy)
    checked = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        s = env.world_state()
        for i in range(n):
            r = next(rows)
            assert (r["episode"], r["step"], r["entity"]) == (str(ep), "0", f"agent{i}")
            got = (s["px"][i], s["py"][i], s["vx"][i], s["vy"][i])
            assert got == tuple(float(r[k]) for k in ("x", "y", "vx", "vy")), f"episode {ep} reset agent {i}"
        for k in range(n):
            r = next(rows)
            assert (s["lx"][k], s["ly"][k]) == (float(r["x"]), float(r["y"])), f"episode {ep} landmark {k}"
        step = 0
        while env.agents:
            step += 1
            acts = ctrl.act(np.stack([obs[a] for a in env.agents]))
            obs, rewards, *_ = env.step({a: acts[i] for i, a in enumerate(env.possible_agents)})
            s, applied = env.world_state(), env.applied_actions()
            for i in range(n):
                r = next(rows)
                assert (r["episode"], r["step"], r["entity"]) == (str(ep), str(step), f"agent{i}")
                want = tuple(float(r[k]) for k in ("x", "y", "vx", "vy", "ax", "ay", "reward"))
                got = (s["px"][i], s["py"][i], s["vx"][i], s["vy"][i], applied[i, 0], applied[i, 1])
                got += (rewards[f"agent_{i}"],)
                assert got == want, f"episode {ep} step {step} agent {i}: {got} != {want}"
                checked += 1
        assert step == 25
    assert next(rows, None) is None, "the trace has more rows than the Python episodes"
    assert checked == episodes * 25 * n


def test_vector_env_worlds_replay_chrono_rollout_per_seed(chrono_bin, tmp_path):
    """reset(seed=[s_0, s_1, ...]): world e plays `chrono rollout --seed s_e`."""
    task, n, beta, seeds = 4, 3, 3.0, [5, 0, 123456789]
    vec = chrono_marl.vector_env(len(seeds), task=task, n_agents=n, beta=beta)
    ctrl = controller(task, n, beta, "none", "scripted")
    traces = []
    for s in seeds:
        rows = rollout(chrono_bin, tmp_path, task, n, beta, "none", "scripted", s, 1)
        traces.append({(int(r["step"]), r["entity"]): r for r in rows})
    obs = vec.reset(seed=seeds)
    for step in range(1, 26):
        obs, rewards, dones = vec.step(ctrl.act(obs))
        for e, trace in enumerate(traces):
            want = [float(trace[(step, f"agent{i}")]["reward"]) for i in range(n)]
            assert rewards[e].tolist() == want, f"world {e} (seed {seeds[e]}) step {step}"
    assert dones.all()


def test_vector_world_zero_is_the_parallel_env_with_the_same_seed():
    """reset(seed=s): world 0 of a vector env plays the episode of parallel_env reset(seed=s)."""
    vec = chrono_marl.vector_env(8, task=2, beta=2.0)
    env = chrono_marl.parallel_env(task=2, beta=2.0)
    ctrl = chrono_marl.ScriptedController(2, beta=2.0)
    vobs = vec.reset(seed=99)
    obs, _ = env.reset(seed=99)
    for step in range(25):
        assert np.array_equal(vobs[0], np.stack([obs[a] for a in env.possible_agents])), step
        vobs, vrew, _ = vec.step(ctrl.act(vobs))
        acts = ctrl.act(np.stack([obs[a] for a in env.possible_agents]))
        obs, rew, *_ = env.step(dict(zip(env.possible_agents, acts)))
        assert vrew[0].tolist() == [rew[a] for a in env.possible_agents], step
    assert np.array_equal(vec.final_obs[0], np.stack([obs[a] for a in env.possible_agents]))
