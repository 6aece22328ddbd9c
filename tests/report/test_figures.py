"""Each figure draws from the results it needs and says what it lacks."""

import numpy as np
import pytest

from ugvbench.report.figures import (
    MissingData,
    extra_ga_hyperparameters,
    fig05_training_metrics,
    fig08_paths,
    fig11_mobile_vs_fixed,
)
from ugvbench.report.results import load_results


def test_unasked_experiments_and_unusable_values(write_results, tmp_path):
    from ugvbench.report.figures import fig07_critic_loss, fig09_generalisation_1

    root = write_results("main-comparison", {"ga-maddpg": 1.0, "maddpg": 0.0}, seeds=2)
    res = load_results(root, ["main-comparison"])
    with pytest.raises(MissingData, match="generalisation-1 was not asked for"):
        fig09_generalisation_1(res)
    up = res.experiments["main-comparison"].tables["updates"]
    up.loc[up.algorithm == "maddpg", "critic_loss"] = np.inf  # a diverged critic
    d = fig07_critic_loss(res)
    labels = d.figure.axes[1].get_legend_handles_labels()[1]
    assert labels == ["GA-MADDPG"]  # the diverged method has no finite loss to draw


def test_figures_name_the_missing_experiment(tmp_path):
    empty = load_results(tmp_path, ["main-comparison", "mobile-vs-fixed-bs"])
    for draw in (fig05_training_metrics, fig08_paths):
        with pytest.raises(MissingData, match="main-comparison has no complete run"):
            draw(empty)
    with pytest.raises(MissingData, match="mobile-vs-fixed-bs"):
        fig11_mobile_vs_fixed(empty)


def test_training_metrics_band_and_caption(write_results):
    res = load_results(
        write_results("main-comparison", {"ga-maddpg": 1.0}, seeds=3), ["main-comparison"]
    )
    d = fig05_training_metrics(res)
    axes = d.figure.axes
    assert [a.get_title()[:3] for a in axes] == ["(a)", "(b)", "(c)"]
    outside = axes[2].lines[0].get_ydata()
    assert outside[0] > 15 and outside[-1] < 1  # the synthetic outside times decay to zero
    assert "3 seeds" in d.caption and "small scale" in d.caption


def test_paths_come_from_the_lowest_seed_and_hyperparameters_keep_change_points(write_results):
    res = load_results(
        write_results("main-comparison", {"ga-maddpg": 1.0}, seeds=2), ["main-comparison"]
    )
    d = fig08_paths(res)
    assert "seed 0" in d.caption and len([a for a in d.figure.axes if a.get_title()]) == 2
    ugv = d.figure.axes[0].lines[1]  # after the sites: the first UGV path
    np.testing.assert_allclose(ugv.get_xdata()[[0, -1]], [-0.5, 0.0])
    h = extra_ga_hyperparameters(res)
    actor = h.figure.axes[0].lines[0]
    assert list(actor.get_xdata()) == [0, 50, 99]  # start, the change at 50, the end
