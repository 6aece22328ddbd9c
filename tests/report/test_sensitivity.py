"""reward-sensitivity: claims 1-3 in every reward setting, the flips, the figure."""

from ugvbench.report.build import make_report
from ugvbench.report.results import load_results
from ugvbench.report.sensitivity import (
    best_other,
    extra_reward_sensitivity,
    robustness,
    settings,
)

from .conftest import ALL_TEN, write_synthetic

#: The study's four: GA-MADDPG far above the others, MADDPG and R-MADDPG above MASAC.
FOUR = {m: ALL_TEN[m] for m in ("ga-maddpg", "maddpg", "r-maddpg", "masac")}
NAMES = ["main-comparison", "reward-sensitivity"]


def test_every_setting_is_checked_and_kept_verdicts_say_so(write_results):
    write_results("main-comparison", ALL_TEN, seeds=3)
    root = write_results("reward-sensitivity", FOUR, seeds=3)
    results = load_results(root, NAMES)
    found = settings(results)
    # main-comparison gives the setting of both weights at 1, its runs of the study's four only
    assert list(found) == ["both weights 1", "w_comm 0.5", "w_comm 2", "w_dist 0.5", "w_dist 2"]
    assert set(found["both weights 1"].evals.algorithm) == set(FOUR)
    one, _, three = robustness(results)
    assert one.summary() == "kept: supported in every setting", one
    assert not one.flips
    # claim 3 on the study's methods: MADDPG and R-MADDPG above MASAC, the one loser it has
    parts = three.verdicts["w_dist 2"].parts
    assert [p.what for p in parts] == ["MADDPG above MASAC", "R-MADDPG above MASAC"]
    assert all(str(p.verdict) == "supported" for p in parts)
    # MATD3 (0) is main-comparison's best other learner, above MASAC (-13): the study is told
    sentence = best_other(results)
    assert (
        "MASAC, is not the best" in sentence and "MATD3" in sentence and "should name" in sentence
    )


def test_a_verdict_that_flips_is_said_in_the_summary(write_results, tmp_path):
    write_results("main-comparison", ALL_TEN, seeds=3)
    # with the communication weight doubled GA-MADDPG ends far below the other three
    cells = {"comm-double": {"ga-maddpg": -80.0}}
    root = write_results("reward-sensitivity", FOUR, seeds=3, cell_levels=cells)
    results = load_results(root, NAMES)
    one = robustness(results)[0]
    assert one.flips
    assert str(one.verdicts["w_comm 2"].verdict) == "not supported"
    assert one.summary().startswith("flips: supported at both weights 1, w_comm 0.5")
    assert one.summary().endswith("not supported at w_comm 2")
    drawing = extra_reward_sensitivity(results)
    left = drawing.figure.axes[0]
    ga = next(line for line in left.get_lines() if line.get_label() == "GA-MADDPG")
    assert list(ga.get_ydata()) == [1, 1, 4, 1, 1]  # its rank per setting
    made = make_report(root, tmp_path / "report", NAMES, formats=("png",), jobs=1)
    assert "Claim 1's verdict flips with the reward weights" in made.summary()
    text = (tmp_path / "report" / "report.md").read_text()
    assert "Claim 1's verdict flips" in text and "| claim | both weights 1 | w_comm 0.5 |" in text


def test_main_comparison_of_another_budget_gives_no_setting(write_results, tmp_path):
    write_results("main-comparison", ALL_TEN, seeds=3)
    root = write_results("reward-sensitivity", FOUR, seeds=3, budget=200)
    results = load_results(root, NAMES)
    assert "both weights 1" not in settings(results)
    assert len(settings(results)) == 4
    one_seed = write_synthetic(tmp_path / "one", "reward-sensitivity", FOUR, seeds=1)
    one = robustness(load_results(one_seed, ["reward-sensitivity"]))[0]
    assert {str(r.verdict) for r in one.verdicts.values()} == {"inconclusive"}
    assert all("too few seeds: 1" in r.reason for r in one.verdicts.values())
