"""render(): frames from chrono's raster renderer (the pictures of `chrono render --out x.gif`)."""

import numpy as np
import pytest

import chrono_marl

#: Agent 0's colour in chrono's palette (crates/render/src/style.rs, Tableau blue).
AGENT0 = np.array([0x4E, 0x79, 0xA7])


def near(img, rgb, tol=8):
    return np.all(np.abs(img.astype(int) - rgb) <= tol, axis=-1)


def test_rgb_frames_show_the_world_and_change_as_it_moves():
    env = chrono_marl.parallel_env(task=4, render_mode="rgb_array")
    obs, _ = env.reset(seed=2)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == (588, 480, 3)  # a 480 px world, its header and legend
    # Not blank: a white page with the grey arena, many colours, and agent 0's blue disc.
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 50
    assert (first == 255).all(axis=-1).mean() < 0.9
    assert near(first, AGENT0).sum() > 200
    ctrl = chrono_marl.ScriptedController(4)
    for _ in range(10):
        acts = ctrl.act(np.stack([obs[a] for a in env.agents]))
        obs, *_ = env.step(dict(zip(env.agents, acts)))
    later = env.render()
    assert later.shape == first.shape
    changed = np.any(later != first, axis=-1).mean()
    assert changed > 0.005, f"only {changed:.4f} of the pixels changed in 10 steps"


def test_agent_zero_is_drawn_where_it_is():
    """The blue pixels' centre moves the way agent 0 moved (y is up in the world, down on screen)."""
    env = chrono_marl.parallel_env(task=0, render_mode="rgb_array")
    env.reset(seed=5)
    s0 = env.world_state()
    c0 = np.argwhere(near(env.render(), AGENT0)).mean(axis=0)
    push = {a: np.array([1.0, 0.0], np.float32) if a == "agent_0" else np.zeros(2, np.float32) for a in env.agents}
    for _ in range(8):
        env.step(push)
    s1 = env.world_state()
    c1 = np.argwhere(near(env.render(), AGENT0)).mean(axis=0)
    assert s1["px"][0] > s0["px"][0] + 0.3
    assert c1[1] > c0[1] + 20, f"blue centre column {c0[1]:.1f} -> {c1[1]:.1f}"


def test_render_without_a_render_mode_warns_and_returns_none():
    env = chrono_marl.parallel_env()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_aec_form_renders_too():
    env = chrono_marl.env(render_mode="rgb_array")
    env.reset(seed=1)
    assert env.render().shape == (588, 480, 3)
