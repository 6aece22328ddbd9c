"""The verdict rule on constructed intervals and on synthetic results with known answers."""

import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.claims import (
    MIN_SEEDS,
    Verdict,
    above,
    check_claims,
    combine,
    sign,
    within,
)
from ugvbench.report.stats import Interval

from .conftest import ALL_TEN, FIVE

S, N, INC = Verdict.SUPPORTED, Verdict.NOT_SUPPORTED, Verdict.INCONCLUSIVE


def iv(low: float, high: float) -> Interval:
    return Interval((low + high) / 2, low, high, 5)


def test_order_trend_and_convergence_rules():
    assert above(iv(2, 3), iv(0, 1)) is S
    assert above(iv(0, 1), iv(2, 3)) is N
    assert above(iv(0, 2), iv(1, 3)) is INC  # overlap
    assert sign(iv(0.5, 1), positive=True) is S and sign(iv(0.5, 1), positive=False) is N
    assert sign(iv(-1, 1), positive=True) is INC
    assert within(iv(-0.05, 0.08), 0.1) is S
    assert within(iv(0.2, 0.3), 0.1) is N
    assert within(iv(0.05, 0.3), 0.1) is INC
    assert combine([S, S]) is S and combine([S, N, INC]) is N and combine([S, INC]) is INC
    assert combine([]) is INC


def _claims(root, names):
    return {c.number: c for c in check_claims(load_results(root, names))}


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


def test_missing_methods_and_experiments_make_claims_inconclusive(write_results):
    levels = {k: v for k, v in ALL_TEN.items() if k != "mqmix"}
    c = _claims(write_results("main-comparison", levels), ["main-comparison", "generalisation-1"])
    assert c[1].verdict is INC and "missing: mqmix" in c[1].reason
    assert c[5].verdict is INC and "generalisation-1 is missing" in c[5].reason


def test_mobile_bs_claim(write_results):
    root = write_results("mobile-vs-fixed-bs", {"ga-maddpg": 10.0})
    c = _claims(root, ["mobile-vs-fixed-bs"])
    assert c[7].verdict is S  # the synthetic mobile BS adds 5 to the comm return throughout
    assert len(c[7].parts) == 2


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


def test_trend_and_convergence_claims_fail_when_training_worsens(write_results):
    root = write_results("main-comparison", ALL_TEN, worsening=True)
    c = _claims(root, ["main-comparison"])
    parts = {p.what: p.verdict for p in c[4].parts}
    assert parts["comm return rises"] is N and parts["collisions fall"] is N
    assert parts["outside times fall"] is N
    assert c[4].verdict is N
    assert c[8].verdict is N, c[8]  # the loss grows by about 5% per update


def test_a_method_with_one_seed_among_many_is_compared_and_named(write_results):
    root = write_results("generalisation-1", {k: v for k, v in FIVE.items() if k != "masac"})
    write_results("generalisation-1", {"masac": 0.0}, seeds=1)
    c = _claims(root, ["generalisation-1"])
    assert c[5].verdict is INC and "too few seeds: 1" in c[5].reason
    assert "would say supported" in c[5].reason
