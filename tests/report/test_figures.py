"""Each figure draws from the results it needs and says what it lacks."""

import numpy as np
import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.figures import (
    MissingData,
    extra_ga_hyperparameters,
    fig05_training_metrics,
    fig08_paths,
    fig11_mobile_vs_fixed,
)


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


def test_paths_come_from_the_lowest_seed_and_hyperparameters_follow_the_genes(write_results):
    res = load_results(
        write_results("main-comparison", {"ga-maddpg": 1.0}, seeds=2), ["main-comparison"]
    )
    d = fig08_paths(res)
    assert "seed 0" in d.caption and len([a for a in d.figure.axes if a.get_title()]) == 2
    ugv = d.figure.axes[0].lines[1]  # after the sites: the first UGV path
    np.testing.assert_allclose(ugv.get_xdata()[[0, -1]], [-0.5, 0.0])
    h = extra_ga_hyperparameters(res)
    actor = h.figure.axes[0].lines[0]  # seed 0: the mean gene per span of gradient steps
    values = actor.get_ydata()
    assert values[0] == pytest.approx(1e-4) and values[-1] == pytest.approx(1.2e-4)
    assert len(h.figure.axes[0].lines) == 2  # one line per seed


def test_comparison_figures_draw_every_method_in_the_spec_order(write_results):
    from ugvbench.report.figures import extra_final_performance, fig06_return

    from .conftest import FIVE

    root = write_results("main-comparison", {"maddpg": 0.0, "ga-maddpg": 1.0}, seeds=2)
    for name in ("generalisation-1", "generalisation-2"):
        write_results(name, FIVE, seeds=2)
    write_results("mobile-vs-fixed-bs", {"ga-maddpg": 1.0}, seeds=2)
    res = load_results(
        root, ["main-comparison", "generalisation-1", "generalisation-2", "mobile-vs-fixed-bs"]
    )
    d = fig06_return(res)
    assert d.figure.legends[0].get_texts()[0].get_text() == "GA-MADDPG"  # spec order
    assert [t.get_text() for t in d.figure.legends[0].get_texts()] == ["GA-MADDPG", "MADDPG"]
    assert "trailing mean over 2 episodes" in d.caption  # a fiftieth of 100 episodes
    f11 = fig11_mobile_vs_fixed(res)
    assert [t.get_text() for t in f11.figure.axes[0].get_legend().get_texts()] == [
        "mobile BS",
        "fixed BS",
    ]
    final = extra_final_performance(res)
    assert len(final.figure.axes) == 8  # three environments and the pooled row, two panels each
    assert "min-max normalised" in final.figure.axes[6].get_title()


def test_the_final_performance_reference_lines_are_named_once_below_the_panels(write_results):
    from ugvbench.report.figures import extra_final_performance

    levels = {"ga-maddpg": 1.0, "maddpg": 0.0, "zero": -5.0, "scripted": 30.0}
    root = write_results("main-comparison", levels, seeds=2)
    write_results("generalisation-1", levels, seeds=2)
    final = extra_final_performance(load_results(root, ["main-comparison", "generalisation-1"]))
    assert all(ax.get_legend() is None for ax in final.figure.axes)  # none over the bars
    texts = [t.get_text() for t in final.figure.legends[0].get_texts()]
    assert texts == ["zero action (reference)", "scripted (reference)"]
