"""generalisation-1 and -2: Fig. 9, 10, claims 5 and 6, and the final-performance figure over
the three comparisons."""

import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.claims import MIN_SEEDS, Verdict
from ugvbench.report.drawing import MissingData
from ugvbench.report.studies import check_claims
from ugvbench.report.studies.generalisation import (
    extra_final_performance,
    fig09_generalisation_1,
)

from ..conftest import FIVE

INC = Verdict.INCONCLUSIVE


def _claims(root, names):
    return {c.number: c for c in check_claims(load_results(root, names))}


def test_inconclusive_when_intervals_overlap(write_results):
    levels = {m: 0.0 for m in FIVE}
    c = _claims(write_results("generalisation-1", levels, spread=10.0), ["generalisation-1"])
    assert c[5].verdict is INC
    assert c[5].parts and all(p.verdict is INC for p in c[5].parts)  # every pair overlaps
    assert c[5].reason == f"0 of {len(c[5].parts)} parts supported"


def test_inconclusive_with_too_few_seeds_and_says_how_many(write_results):
    root = write_results("generalisation-2", FIVE, seeds=MIN_SEEDS - 1)
    c = _claims(root, ["generalisation-2"])
    assert c[6].verdict is INC
    assert f"too few seeds: {MIN_SEEDS - 1}" in c[6].reason
    assert "would say supported" in c[6].reason  # the estimates alone order them as claimed
    # and no part reads "supported" on those seeds either: each says what its estimates alone say
    assert c[6].parts and all(p.verdict is INC for p in c[6].parts)
    assert any(p.numbers.endswith("the estimates alone: supported") for p in c[6].parts)


def test_a_method_with_one_seed_among_many_is_compared_and_named(write_results):
    root = write_results("generalisation-1", {k: v for k, v in FIVE.items() if k != "masac"})
    write_results("generalisation-1", {"masac": 0.0}, seeds=1)
    c = _claims(root, ["generalisation-1"])
    assert c[5].verdict is INC and "too few seeds: 1" in c[5].reason
    assert "would say supported" in c[5].reason


def test_an_unasked_generalisation_is_not_drawn(write_results):
    root = write_results("main-comparison", {"ga-maddpg": 1.0, "maddpg": 0.0}, seeds=2)
    with pytest.raises(MissingData, match="generalisation-1 was not asked for"):
        fig09_generalisation_1(load_results(root, ["main-comparison"]))


def test_the_final_performance_pools_the_three_environments(write_results):
    root = write_results("main-comparison", {"maddpg": 0.0, "ga-maddpg": 1.0}, seeds=2)
    for name in ("generalisation-1", "generalisation-2"):
        write_results(name, FIVE, seeds=2)
    res = load_results(root, ["main-comparison", "generalisation-1", "generalisation-2"])
    final = extra_final_performance(res)
    assert len(final.figure.axes) == 8  # three environments and the pooled row, two panels each
    assert "min-max normalised" in final.figure.axes[6].get_title()


def test_the_final_performance_reference_lines_are_named_once_below_the_panels(write_results):
    levels = {"ga-maddpg": 1.0, "maddpg": 0.0, "zero": -5.0, "scripted": 30.0}
    root = write_results("main-comparison", levels, seeds=2)
    write_results("generalisation-1", levels, seeds=2)
    final = extra_final_performance(load_results(root, ["main-comparison", "generalisation-1"]))
    assert all(ax.get_legend() is None for ax in final.figure.axes)  # none over the bars
    texts = [t.get_text() for t in final.figure.legends[0].get_texts()]
    assert texts == ["zero action (reference)", "scripted (reference)"]
