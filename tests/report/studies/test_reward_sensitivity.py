"""reward-sensitivity: claims 1-3 in every reward setting, the flips, the figure."""

import pytest

from ugvbench.evidence.results import load_results
from ugvbench.report.build import make_report
from ugvbench.report.claims import ClaimResult, Verdict
from ugvbench.report.document import escape_markdown
from ugvbench.report.readme import readme_block
from ugvbench.report.stats import Interval
from ugvbench.report.studies.reward_sensitivity import (
    BaselineGap,
    BestOther,
    Robustness,
    SensitivityFindings,
    baseline_gap,
    best_other,
    best_other_sentence,
    extra_reward_sensitivity,
    flip_sentences,
    gap_sentence,
    robustness,
    settings,
)

from ..conftest import ALL_TEN, write_synthetic

#: The study's four: GA-MADDPG far above the others, MADDPG and R-MADDPG above RMAPPO.
FOUR = {m: ALL_TEN[m] for m in ("ga-maddpg", "maddpg", "r-maddpg", "rmappo")}
NAMES = ["main-comparison", "reward-sensitivity"]
LABELS = ["SPEC 5's weights", "w_comm 0.25", "w_comm 1", "w_dist 0.5", "w_dist 2"]


@pytest.mark.slow
def test_every_setting_is_checked_with_the_study_s_methods_and_seeds(write_results):
    write_results("main-comparison", ALL_TEN, seeds=5)
    root = write_results("reward-sensitivity", FOUR, seeds=3)
    results = load_results(root, NAMES)
    found = settings(results)
    # main-comparison gives the setting of both weights at 1: the study's four, seeds 0-2
    assert list(found) == LABELS
    assert set(found["SPEC 5's weights"].evals.algorithm) == set(FOUR)
    assert {n for r in found.values() for n in r.seeds().values()} == {3}
    one, _, three = robustness(results)
    assert one.summary() == "kept: supported in every setting", one
    assert not one.flips
    # claim 3 on the study's methods: MADDPG and R-MADDPG above RMAPPO, the one loser it has
    parts = three.verdicts["w_dist 2"].parts
    assert [p.what for p in parts] == ["MADDPG above RMAPPO", "R-MADDPG above RMAPPO"]
    assert all(str(p.verdict) == "supported" for p in parts)
    # MATD3 (0) is main-comparison's best other learner, above RMAPPO (-11): the study is told,
    # and what naming it would cost claim 3
    fourth = best_other(results)
    assert fourth.fourth == ("rmappo",) and fourth.best == "matd3" and fourth.others == 7
    assert fourth.checked and not fourth.chosen and fourth.costs_claim3


@pytest.mark.slow
def test_a_verdict_that_flips_is_said_in_the_summary_and_the_readme(write_results, tmp_path):
    best = {**ALL_TEN, "matd3": -20.0, "rmatd3": -20.0, "rmappo": -5.0}  # RMAPPO the best other
    write_results("main-comparison", best, seeds=3)
    # with the communication weight doubled GA-MADDPG ends far below the other three; with the
    # distance weight halved level with MADDPG
    cells = {"comm-double": {"ga-maddpg": -80.0}, "dist-half": {"ga-maddpg": -10.0}}
    root = write_results("reward-sensitivity", FOUR, seeds=3, cell_levels=cells)
    results = load_results(root, NAMES)
    fourth = best_other(results)
    assert fourth.best == "rmappo" and fourth.chosen and not fourth.costs_claim3
    one = robustness(results)[0]
    assert one.flips
    assert str(one.verdicts["w_comm 1"].verdict) == "not supported"
    assert str(one.verdicts["w_dist 0.5"].verdict) == "inconclusive"
    assert one.summary() == (
        "flips: supported at SPEC 5's weights, w_comm 0.25, w_dist 2; not supported at w_comm 1; "
        "inconclusive at w_dist 0.5"
    )
    drawing = extra_reward_sensitivity(results)
    left = drawing.figure.axes[0]
    ga = next(line for line in left.get_lines() if line.get_label() == "GA-MADDPG")
    ranks = list(ga.get_ydata())  # per setting; level with MADDPG at w_dist 0.5
    assert ranks[:3] == [1, 1, 4] and ranks[4] == 1
    made = make_report(root, tmp_path / "report", NAMES, formats=("png",), jobs=1)
    found = made.findings["reward_sensitivity"]
    assert 1 in {r.number for r in found.flipped}
    # the flips are the report's and the README's headlines, and the table has every setting
    flips = flip_sentences(found)
    assert made.headlines == flips and made.summary().endswith(" ".join(flips))
    text = (tmp_path / "report" / "report.md").read_text()
    assert r"| claim | SPEC 5's weights | w\_comm 0.25 |" in text
    block = readme_block(made, "results", "fig06.png")
    assert all(escape_markdown(flip, start=False) in block for flip in flips)


@pytest.mark.slow
def test_missing_settings_are_columns_and_one_seed_keeps_nothing(write_results, tmp_path):
    write_results("main-comparison", ALL_TEN, seeds=3)
    root = write_results("reward-sensitivity", FOUR, seeds=3, budget=200, variants=["dist-half"])
    results = load_results(root, NAMES)
    assert list(settings(results)) == ["w_dist 0.5"]  # main-comparison: another budget
    gap = baseline_gap(results)
    assert gap.kind == "mismatch"
    assert (
        gap.mismatch
        == "stored at the small scale with 100 episodes, the study at the small with 200"
    )
    one = robustness(results)[0]
    assert list(one.verdicts) == LABELS and one.verdicts["w_comm 1"] is None
    assert one.summary() == (
        "kept: supported in the 1 of 5 settings stored; missing: SPEC 5's weights, w_comm 0.25, "
        "w_comm 1, w_dist 2"
    )
    made = make_report(root, tmp_path / "report", NAMES, formats=("png",), jobs=1)
    table = (tmp_path / "report" / "report.md").read_text().split("under other reward")[1]
    assert "| 1 | missing | missing | missing | supported | missing |" in table
    one_seed = write_synthetic(tmp_path / "one", "reward-sensitivity", FOUR, seeds=1)
    one = robustness(load_results(one_seed, ["reward-sensitivity"]))[0]
    assert {str(r.verdict) for r in one.verdicts.values() if r} == {"inconclusive"}
    assert one.summary().startswith("inconclusive in the 4 of 5 settings stored")
    # the report keeps the rows it printed, claim by claim
    kept = [(r.number, r.summary()) for r in made.findings["reward_sensitivity"].rows]
    assert kept == [(r.number, r.summary()) for r in robustness(results)]
    assert [n for n, _ in kept] == [1, 2, 3]


@pytest.mark.slow
def test_a_setting_that_lacks_some_of_the_study_s_runs_is_drawn_but_not_ranked(write_results):
    write_results("main-comparison", ALL_TEN, seeds=3)
    write_results("reward-sensitivity", FOUR, seeds=3, variants=["dist-half", "dist-double"])
    # w_comm 0.25 holds GA-MADDPG alone, w_comm 1 MADDPG at 2 of 3 seeds
    write_results("reward-sensitivity", {"ga-maddpg": 20.0}, seeds=3, variants=["comm-half"])
    three = {m: v for m, v in FOUR.items() if m != "maddpg"}
    write_results("reward-sensitivity", three, seeds=3, variants=["comm-double"])
    root = write_results("reward-sensitivity", {"maddpg": 10.0}, seeds=2, variants=["comm-double"])
    drawing = extra_reward_sensitivity(load_results(root, NAMES))
    left, right = drawing.figure.axes[:2]
    ticks = [t.get_text() for t in left.get_xticklabels()]
    assert [t.endswith("(partial)") for t in ticks] == [False, True, True, False, False]
    ga = next(line for line in left.get_lines() if line.get_label() == "GA-MADDPG")
    assert list(ga.get_xdata()) == [0, 3, 4]  # alone at w_comm 0.25, it is not ranked first
    assert "w_comm 0.25 (no MADDPG, R-MADDPG, RMAPPO)" in drawing.caption
    assert "w_comm 1 (MADDPG 2 of 3 seeds)" in drawing.caption
    # panel (b) still shows what each partial setting holds
    labels = [t.get_text() for t in right.get_yticklabels()]
    assert "w_comm 0.25: GA-MADDPG" in labels and "w_comm 0.25: MADDPG" not in labels


def test_the_sentences_are_written_from_the_findings():
    iv = Interval(0.0, -1.0, 1.0, 3)
    other = BestOther(("rmappo",), 7, best="matd3", score=iv, scale="small")
    text = best_other_sentence(other)
    assert text.startswith(
        "The study's fourth method, RMAPPO, is not the best of main-comparison's"
    )
    assert "should name it" in text and "claim 3 would then have none of its losers" in text
    chosen = BestOther(("rmappo",), 7, best="rmappo", score=iv, scale="small")
    assert best_other_sentence(chosen).startswith("The study's fourth method, RMAPPO, is the best")
    apart = BestOther(("rmappo",), 7, mismatch="stored at the paper scale")
    assert not apart.checked and "is not checked against main-comparison: it is stored" in (
        best_other_sentence(apart)
    )
    assert "holds no other learner yet" in best_other_sentence(BestOther(("rmappo",), 0))
    assert gap_sentence(BaselineGap("no-run")) == "main-comparison has no complete run"
    assert gap_sentence(BaselineGap("mismatch", "stored at x")) == "main-comparison is stored at x"
    assert "no run of the study's methods" in gap_sentence(BaselineGap("no-methods"))

    def verdict(v: Verdict) -> ClaimResult:
        return ClaimResult(2, "reward-sensitivity", "claim", "result", v, "why")

    kept = Robustness(1, {"a": verdict(Verdict.SUPPORTED), "b": None})
    flips = Robustness(2, {"a": verdict(Verdict.SUPPORTED), "b": verdict(Verdict.NOT_SUPPORTED)})
    found = SensitivityFindings([kept, flips], None, None)
    assert found.flipped == [flips]
    assert flip_sentences(found) == [
        "Claim 2's verdict flips with the reward weights (reward-sensitivity): supported at a; "
        "not supported at b."
    ]
