"""Smoothing, alignment and the IQM band of learning curves."""

import numpy as np
import pandas as pd
import pytest

from ugvbench.report.curves import curves, learning_curve, smoothed, smoothing_window
from ugvbench.report.stats import bootstrap_ci, iqm


def test_trailing_mean_uses_fewer_points_at_the_start():
    np.testing.assert_allclose(smoothed(np.array([2.0, 4.0, 6.0, 8.0]), 2), [2, 3, 5, 7])
    np.testing.assert_allclose(smoothed(np.array([1.0, 2.0]), 1), [1, 2])
    assert smoothing_window(60_000) == 1200 and smoothing_window(10) == 1


def _table(runs: int, n: int) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    return pd.DataFrame(
        [
            {"run_id": f"r{r}", "algorithm": "a", "episode": e, "return": rng.normal(r, 1.0)}
            for r in range(runs)
            for e in range(n)
        ]
    )


def test_curve_is_the_iqm_across_runs_with_a_band_per_point():
    df = _table(4, 30)
    c = learning_curve(df, "episode", "return", window=1)
    assert c is not None and c.runs == 4 and len(c.x) == 30
    wide = df.pivot(index="run_id", columns="episode", values="return").to_numpy()
    np.testing.assert_allclose(c.estimate, iqm(wide, axis=0))
    # runs are resampled whole: each point's band is that column's own bootstrap interval
    for j in (0, 17):
        i = bootstrap_ci(wide[:, j])
        assert (c.low[j], c.high[j]) == pytest.approx((i.low, i.high))
    assert np.all(c.low <= c.estimate) and np.all(c.estimate <= c.high)


def test_points_are_thinned_and_agents_averaged_and_unshared_x_dropped():
    df = _table(2, 500)
    c = learning_curve(df, "episode", "return", points=50)
    assert len(c.x) == 50 and c.x[0] == 0 and c.x[-1] == 499 and c.window == 10
    assert c.span == 10  # episodes: one per point
    spaced = df.assign(episode=df["episode"] * 120 + 119)  # windows of 120 episodes
    assert learning_curve(spaced, "episode", "return", points=50).span == 1_200
    per_agent = pd.DataFrame(
        {
            "run_id": "r",
            "update": [0, 0, 1, 1, 2],
            "agent": [0, 1, 0, 1, 0],
            "loss": [1, 3, 2, 4, 9],
        }
    )
    c = learning_curve(per_agent, "update", "loss", window=1)
    np.testing.assert_allclose(c.estimate, [2.0, 3.0, 9.0])
    two = pd.concat([per_agent, per_agent.assign(run_id="s").iloc[:4]])
    assert list(learning_curve(two, "update", "loss", window=1).x) == [0, 1]  # 2: one run only


def test_curves_follow_the_order_and_skip_absent_groups():
    df = pd.concat([_table(2, 5), _table(2, 5).assign(algorithm="b")])
    assert [c.label for c in curves(df, "algorithm", ["b", "zz", "a"], "episode", "return")] == [
        "b",
        "a",
    ]
    assert learning_curve(df.assign(**{"return": np.nan}), "episode", "return") is None
