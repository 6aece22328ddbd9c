"""ugv-scaling: 2-8 UGVs from the paper's scenarios and the study, claim 11 and its figure."""

import numpy as np
import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.studies import check_claims
from ugvbench.report.studies.ugv_scaling import extra_ugv_scaling, scaling_results, sizes

PAIR = {"ga-maddpg": 20.0, "maddpg": 0.0}
NAMES = ["generalisation-2", "main-comparison", "generalisation-1", "ugv-scaling"]


def _write_all(write_results, **kw):
    for name in NAMES[:3]:  # five seeds, of which the study takes its three
        write_results(name, {**PAIR, "masac": 5.0, "zero": -5.0}, seeds=5)
    return write_results("ugv-scaling", PAIR, seeds=3, **kw)


@pytest.mark.slow
def test_the_paper_scenarios_and_the_study_give_five_sizes(write_results):
    results = load_results(_write_all(write_results), NAMES)
    res = scaling_results(results)
    assert sizes(res) == {
        "2 UGVs (generalisation-2)": 2,
        "3 UGVs (main-comparison)": 3,
        "4 UGVs (generalisation-1)": 4,
        "6 UGVs (ugvs-6)": 6,
        "8 UGVs (ugvs-8)": 8,
    }
    assert set(res.evals.algorithm) == set(PAIR)  # the study's methods only
    assert set(res.seeds().values()) == {3}  # and its seeds
    claim = next(c for c in check_claims(results, "beyond") if c.number == 11)
    assert str(claim.verdict) == "supported", claim
    assert len(claim.parts) == 5 and claim.parts[0].what.startswith("2 UGVs")
    drawing = extra_ugv_scaling(results)
    left, right = drawing.figure.axes
    assert [t for t in left.get_xticks()] == [2, 3, 4, 6, 8]
    # the fixture records a wall time of one minute per UGV: the median line says so
    median = next(line for line in right.get_lines() if line.get_label() == "MADDPG")
    np.testing.assert_allclose(median.get_ydata(), [2, 3, 4, 6, 8])
    assert "generalisation-2, main-comparison, generalisation-1" in drawing.caption


@pytest.mark.slow
def test_a_size_where_ga_maddpg_is_not_above_is_not_supported(write_results):
    root = _write_all(write_results, cell_levels={"ugvs-8": {"ga-maddpg": -60.0}})
    claim = next(c for c in check_claims(load_results(root, NAMES), "beyond") if c.number == 11)
    assert str(claim.verdict) == "not supported"
    assert [str(p.verdict) for p in claim.parts][-1] == "not supported"


def test_missing_scenarios_make_the_claim_inconclusive_and_are_named(write_results):
    root = write_results("ugv-scaling", PAIR, seeds=3)
    write_results("generalisation-1", {"masac": 5.0}, seeds=3)  # neither of the two methods
    write_results("main-comparison", PAIR, seeds=3, budget=200)
    claim = next(c for c in check_claims(load_results(root, NAMES), "beyond") if c.number == 11)
    assert str(claim.verdict) == "inconclusive"
    assert "generalisation-2 (no complete run)" in claim.reason
    assert "generalisation-1 (no run of ga-maddpg, maddpg)" in claim.reason
    assert (
        "main-comparison (stored at the small scale with 200 episodes, the study at the small "
        "with 100)"
    ) in claim.reason
    assert "the estimates alone would say supported" in claim.reason


@pytest.mark.slow
def test_results_that_cannot_be_merged_make_the_claim_inconclusive(write_results, monkeypatch):
    from ugvbench.report.studies import ugv_scaling

    root = _write_all(write_results)

    def mixed(res):
        raise ValueError("mix")

    monkeypatch.setattr(ugv_scaling, "_n_ugvs", mixed)
    claim = next(c for c in check_claims(load_results(root, NAMES), "beyond") if c.number == 11)
    assert str(claim.verdict) == "inconclusive" and claim.reason == "check failed: mix"
