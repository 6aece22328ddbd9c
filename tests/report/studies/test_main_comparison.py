"""main-comparison: Fig. 5-8, GA-MADDPG's hyperparameters and claims 1-4 and 8, on synthetic
results with known answers."""

import numpy as np
import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.claims import Verdict
from ugvbench.report.drawing import MissingData
from ugvbench.report.studies import check_claims
from ugvbench.report.studies.main_comparison import (
    extra_ga_hyperparameters,
    fig05_training_metrics,
    fig06_return,
    fig07_critic_loss,
    fig08_paths,
)

from ..conftest import ALL_TEN

S, N, INC = Verdict.SUPPORTED, Verdict.NOT_SUPPORTED, Verdict.INCONCLUSIVE


def _claims(root, names):
    return {c.number: c for c in check_claims(load_results(root, names))}


# --- the claims --------------------------------------------------------------------------------
def test_supported_when_ga_maddpg_is_clearly_best(write_results):
    root = write_results("main-comparison", ALL_TEN)
    c = _claims(root, ["main-comparison"])
    assert c[1].verdict is S, c[1]
    assert c[3].verdict is S, c[3]
    assert c[4].verdict is S, c[4]  # comm rises, collisions and outside fall to near zero
    assert c[8].verdict is S, c[8]  # the synthetic loss decays to a constant
    assert "GA-MADDPG" in c[1].result and "[" in c[1].result


def test_not_supported_when_a_rival_is_clearly_above(write_results):
    levels = {**ALL_TEN, "masac": 40.0}
    c = _claims(write_results("main-comparison", levels), ["main-comparison"])
    assert c[1].verdict is N
    assert any(p.verdict is N and "MASAC" in p.what for p in c[1].parts)
    assert c[3].verdict is N  # MASAC now beats MADDPG and R-MADDPG


@pytest.mark.parametrize(("ga", "rivals", "verdict"), [(4.0, 40.0, S), (40.0, 4.0, N)])
def test_convergence_speed(write_results, ga, rivals, verdict):
    taus = {"ga-maddpg": ga, "maddpg": rivals, "r-maddpg": rivals}
    c = _claims(write_results("main-comparison", ALL_TEN, taus=taus), ["main-comparison"])
    assert c[2].verdict is verdict, c[2]
    assert "episodes until" in c[2].result


def test_a_method_that_never_improves_counts_its_budget_in_the_speed_claim(write_results):
    levels = {**ALL_TEN, "maddpg": -45.0}  # ends below the common start (-40)
    taus = {"ga-maddpg": 4.0, "maddpg": 15.0, "r-maddpg": 40.0}
    c = _claims(write_results("main-comparison", levels, taus=taus), ["main-comparison"])
    assert c[2].verdict is S, c[2]
    assert "MADDPG ends at or below the start" in c[2].result
    assert "runs that never reach it count their budget: MADDPG 5" in c[2].result


@pytest.mark.slow
def test_trend_and_convergence_claims_fail_when_training_worsens(write_results):
    root = write_results("main-comparison", ALL_TEN, worsening=True)
    c = _claims(root, ["main-comparison"])
    parts = {p.what: p.verdict for p in c[4].parts}
    assert parts["comm return rises"] is N and parts["collisions fall"] is N
    assert parts["outside times fall"] is N
    assert c[4].verdict is N
    assert c[8].verdict is N, c[8]  # the loss grows by about 5% per update


# --- the figures -------------------------------------------------------------------------------
def test_a_diverged_critic_has_no_loss_to_draw(write_results):
    root = write_results("main-comparison", {"ga-maddpg": 1.0, "maddpg": 0.0}, seeds=2)
    res = load_results(root, ["main-comparison"])
    up = res.experiments["main-comparison"].tables["updates"]
    up.loc[up.algorithm == "maddpg", "critic_loss"] = np.inf  # a diverged critic
    d = fig07_critic_loss(res)
    labels = d.figure.axes[1].get_legend_handles_labels()[1]
    assert labels == ["GA-MADDPG"]  # the diverged method has no finite loss to draw


def test_figures_name_the_missing_experiment(tmp_path):
    empty = load_results(tmp_path, ["main-comparison"])
    for draw in (fig05_training_metrics, fig08_paths):
        with pytest.raises(MissingData, match="main-comparison has no complete run"):
            draw(empty)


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


def test_the_return_figure_draws_every_method_in_the_spec_order(write_results):
    root = write_results("main-comparison", {"maddpg": 0.0, "ga-maddpg": 1.0}, seeds=2)
    d = fig06_return(load_results(root, ["main-comparison"]))
    assert d.figure.legends[0].get_texts()[0].get_text() == "GA-MADDPG"  # spec order
    assert [t.get_text() for t in d.figure.legends[0].get_texts()] == ["GA-MADDPG", "MADDPG"]
    assert "trailing mean over 2 episodes" in d.caption  # a fiftieth of 100 episodes
