"""mobile-vs-fixed-bs: Fig. 11 and claim 7."""

import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.claims import Verdict
from ugvbench.report.drawing import MissingData
from ugvbench.report.studies import check_claims
from ugvbench.report.studies.mobile_bs import fig11_mobile_vs_fixed


def test_mobile_bs_claim(write_results):
    root = write_results("mobile-vs-fixed-bs", {"ga-maddpg": 10.0})
    c = {c.number: c for c in check_claims(load_results(root, ["mobile-vs-fixed-bs"]))}
    assert c[7].verdict is Verdict.SUPPORTED  # the synthetic mobile BS adds 5 throughout
    assert len(c[7].parts) == 2


def test_the_figure_draws_both_variants_in_the_spec_order_or_names_what_it_lacks(
    write_results, tmp_path
):
    with pytest.raises(MissingData, match="mobile-vs-fixed-bs"):
        fig11_mobile_vs_fixed(load_results(tmp_path, ["mobile-vs-fixed-bs"]))
    root = write_results("mobile-vs-fixed-bs", {"ga-maddpg": 1.0}, seeds=2)
    f11 = fig11_mobile_vs_fixed(load_results(root, ["mobile-vs-fixed-bs"]))
    assert [t.get_text() for t in f11.figure.axes[0].get_legend().get_texts()] == [
        "mobile BS",
        "fixed BS",
    ]
