"""The verdict rule on constructed intervals, and what a claim is when what it needs is missing."""

from ugvbench.evidence.results import load_results
from ugvbench.report.claims import Verdict, above, below, combine, sign, within
from ugvbench.report.stats import Interval
from ugvbench.report.studies import check_claims

from .conftest import ALL_TEN

S, N, INC = Verdict.SUPPORTED, Verdict.NOT_SUPPORTED, Verdict.INCONCLUSIVE


def iv(low: float, high: float) -> Interval:
    return Interval((low + high) / 2, low, high, 5)


def test_order_trend_and_convergence_rules():
    assert above(iv(2, 3), iv(0, 1)) is S
    assert above(iv(0, 1), iv(2, 3)) is N
    assert above(iv(0, 2), iv(1, 3)) is INC  # overlap
    assert below(iv(0, 1), iv(2, 3)) is S and below(iv(2, 3), iv(0, 1)) is N
    assert below(iv(0, 2), iv(1, 3)) is INC
    assert sign(iv(0.5, 1), positive=True) is S and sign(iv(0.5, 1), positive=False) is N
    assert sign(iv(-1, 1), positive=True) is INC
    assert within(iv(-0.05, 0.08), 0.1) is S
    assert within(iv(0.2, 0.3), 0.1) is N
    assert within(iv(0.05, 0.3), 0.1) is INC
    assert combine([S, S]) is S and combine([S, N, INC]) is N and combine([S, INC]) is INC
    assert combine([]) is INC


def test_missing_methods_and_experiments_make_claims_inconclusive(write_results):
    levels = {k: v for k, v in ALL_TEN.items() if k != "mqmix"}
    root = write_results("main-comparison", levels)
    results = load_results(root, ["main-comparison", "generalisation-1"])
    c = {c.number: c for c in check_claims(results)}
    assert c[1].verdict is INC and "missing: mqmix" in c[1].reason
    assert c[5].verdict is INC and "generalisation-1 is missing" in c[5].reason
