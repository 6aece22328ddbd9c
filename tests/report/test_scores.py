"""Per-run scores on tiny tables whose answers are computed by hand."""

import numpy as np
import pandas as pd
import pytest

from ugvbench.report.scores import (
    episodes_to_threshold,
    final_scores,
    intervals,
    loss_change,
    window_scores,
)
from ugvbench.report.stats import iqm

LABELS = {"scenario": "main", "algorithm": "maddpg", "seed": 0, "run_id": "r0"}


def _episodes(values, **labels):
    return pd.DataFrame({**LABELS, **labels, "episode": np.arange(len(values)), "return": values})


def test_final_scores_average_the_last_round_only():
    ev = pd.DataFrame(
        {**LABELS, "eval_round": [0, 0, 1, 1], "eval_episode": [0, 1, 0, 1], "return": [9, 9, 1, 3]}
    )
    assert final_scores(ev)["score"].tolist() == [2.0]


def test_window_scores_take_the_first_and_last_tenth():
    ep = _episodes(np.arange(20.0))  # a tenth of 20 episodes: 2
    assert window_scores(ep, "return", "first")["score"].item() == 0.5
    assert window_scores(ep, "return", "last")["score"].item() == 18.5
    with pytest.raises(ValueError, match="where"):
        window_scores(ep, "return", "middle")


def test_episodes_to_threshold_counts_episodes_and_flags_runs_that_never_reach_it():
    ep = pd.concat(
        [
            _episodes([0, 0, 4, 4, 4]),  # 2-episode mean: 0, 0, 2, 4, 4
            _episodes([0, 0, 0, 0, 0], seed=1, run_id="r1"),
        ]
    )
    out = episodes_to_threshold(ep, threshold=3.0, window=2).set_index("run_id")
    assert out.loc["r0", "score"] == 4 and bool(out.loc["r0", "reached"])
    assert out.loc["r1", "score"] == 5 and not bool(out.loc["r1", "reached"])


def test_on_windows_of_episodes_the_trailing_mean_spans_episodes_and_the_count_is_the_budget():
    windowed = _episodes([0, 0, 4, 4, 4]).assign(episode=lambda d: d["episode"] * 100 + 99)
    out = episodes_to_threshold(windowed, threshold=3.0, window=200)  # 2 windows of 100
    assert out["score"].item() == 400 and bool(out["reached"].item())
    never = episodes_to_threshold(windowed, threshold=9.0, window=200)
    assert never["score"].item() == 500 and not bool(never["reached"].item())


def test_one_lucky_episode_before_a_full_window_is_not_a_level():
    ep = _episodes([9, 0, 0, 0, 9, 9])  # 3-episode means: (9, 4.5,) 3, 0, 3, 6
    assert episodes_to_threshold(ep, threshold=5.0, window=3)["score"].item() == 6


def test_loss_change_compares_the_last_two_tenths_after_averaging_agents():
    u = np.repeat(np.arange(20), 2)
    loss = np.where(u >= 18, 1.0, 2.0) + np.tile([0.5, -0.5], 20)  # agents average to 1 or 2
    up = pd.DataFrame({**LABELS, "update": u, "agent": np.tile([0, 1], 20), "critic_loss": loss})
    assert loss_change(up)["score"].item() == pytest.approx((1.0 - 2.0) / 2.0)


def test_intervals_are_iqms_per_method():
    scores = pd.DataFrame({"algorithm": ["a"] * 4 + ["b"] * 4, "score": [1, 2, 3, 100, 5, 5, 5, 5]})
    ivs = intervals(scores)
    assert ivs["a"].estimate == pytest.approx(iqm([1, 2, 3, 100])) == 2.5
    assert ivs["b"].low == ivs["b"].high == 5


def test_min_max_normalisation_is_per_task():
    from ugvbench.report.scores import min_max_normalised

    scores = pd.DataFrame(
        {"experiment": ["a", "a", "a", "b", "b"], "score": [0, 5, 10, -300, -300]}
    )
    assert min_max_normalised(scores)["score"].tolist() == [0.0, 0.5, 1.0, 0.5, 0.5]
