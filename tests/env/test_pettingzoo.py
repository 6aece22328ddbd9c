"""The PettingZoo ParallelEnv passes the official API and seed tests in every configuration."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test

from ugvbench.env import SCENARIOS, ConfigError, parallel_env

# the API tests report problems as warnings: make them failures
pytestmark = pytest.mark.filterwarnings("error::UserWarning")

CONFIGS = [(s, c, m) for s in sorted(SCENARIOS) for c in (True, False) for m in (True, False)]


@pytest.mark.parametrize(("scenario", "continuous", "mobile"), CONFIGS)
def test_official_parallel_api_and_seed_tests(scenario, continuous, mobile):
    def make():
        return parallel_env(scenario, continuous_actions=continuous, mobile_bs=mobile)

    parallel_api_test(make(), num_cycles=200)
    parallel_seed_test(make, num_cycles=100)


def test_spaces_agents_and_episode_end():
    env = parallel_env("main")
    assert env.possible_agents == ["ugv_0", "ugv_1", "ugv_2", "bs_0"]
    assert env.observation_space("ugv_0").shape == (27,)
    assert env.observation_space("bs_0").shape == (23,)
    assert env.action_space("ugv_0").shape == (2,)
    obs, infos = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents) and set(infos) == set(env.possible_agents)
    for t in range(25):
        obs, rew, term, trunc, info = env.step(
            {a: env.action_space(a).sample() for a in env.agents}
        )
        assert len(set(rew.values())) == 1  # one team reward
        assert "sir_db" in info["ugv_0"] and "collisions" in info["bs_0"]
        assert all(not v for v in term.values())
        assert all(trunc.values()) == (t == 24)
    assert env.agents == []
    assert env.state().shape == env.state_space.shape
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_same_seed_same_episode_different_seed_different():
    a, b = parallel_env("main"), parallel_env("main")
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    np.testing.assert_array_equal(oa["ugv_1"], ob["ugv_1"])
    oc, _ = b.reset(seed=6)
    assert not np.array_equal(oa["ugv_1"], oc["ugv_1"])


def test_factory_validates_overrides():
    with pytest.raises(ConfigError, match="n_targets"):
        parallel_env("main", n_targets=-2)


def test_rgb_array_rendering_passes_the_official_render_test_and_draws_the_state():
    from pettingzoo.utils.conversions import parallel_to_aec

    render_test(lambda render_mode=None: parallel_to_aec(parallel_env(render_mode=render_mode)))
    env = parallel_env("main", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(5):
        env.step({a: np.ones(2) for a in env.agents})
    later = env.render()
    assert first.shape == later.shape == (480, 480, 3) and first.dtype == np.uint8
    assert (first != later).any()  # the vehicles moved, and their trails grew
    assert parallel_env("main").render() is None
    with pytest.raises(ValueError, match="render_mode: 'video' is not one of"):
        parallel_env("main", render_mode="video")


def test_human_rendering_shows_the_rgb_frame_in_one_window_and_closes_it(monkeypatch):
    """``render_mode="human"``: the rgb_array frame in one matplotlib window, updated each
    call and closed by ``close()``; nothing without a display. (No X server here: the window
    is matplotlib's non-interactive Agg one, whose show and pause open nothing.)"""
    import matplotlib.pyplot as plt

    from ugvbench.env import render

    plt.switch_backend("Agg")
    monkeypatch.setattr(render, "has_display", lambda: False)
    headless = parallel_env("main", render_mode="human")
    headless.reset(seed=0)
    assert headless.render() is None and not render._WINDOW  # nothing opened
    monkeypatch.setattr(render, "has_display", lambda: True)
    monkeypatch.setattr(plt, "pause", lambda interval: None)
    env, same = (
        parallel_env("main", render_mode="human"),
        parallel_env("main", render_mode="rgb_array"),
    )
    for e in (env, same):
        e.reset(seed=3)
    figures = len(plt.get_fignums())
    for _ in range(3):
        assert env.render() is None
        shown = render._WINDOW["image"].get_array()
        np.testing.assert_array_equal(shown, same.render())
        for e in (env, same):
            e.step({a: np.full(2, 0.5) for a in e.agents})
    assert len(plt.get_fignums()) == figures + 1  # one window, updated
    env.close()
    assert not render._WINDOW and len(plt.get_fignums()) == figures
