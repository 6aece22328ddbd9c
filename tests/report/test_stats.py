"""IQM, bootstrap intervals and probability of improvement on cases with known answers."""

import numpy as np
import pytest

from ugvbench.report.stats import Interval, bootstrap_ci, iqm, probability_of_improvement


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([1, 2, 3, 4, 100, -100, 5, 6]) == pytest.approx(np.mean([2, 3, 4, 5]))
    assert iqm(np.arange(8.0)) == pytest.approx(3.5)
    assert iqm([1.0, 1.0, 1.0, 1.0]) == 1.0


def test_interval_brackets_the_iqm_and_is_repeatable():
    x = np.random.default_rng(0).normal(10.0, 2.0, size=40)
    a, b = bootstrap_ci(x, seed=3), bootstrap_ci(x, seed=3)
    assert a == b
    assert a.low < a.estimate < a.high and a.n == 40
    assert a.estimate == pytest.approx(iqm(x))
    assert a.low > 9.0 and a.high < 11.5
    wide = bootstrap_ci(x[:5], seed=3)
    assert wide.high - wide.low > a.high - a.low  # fewer runs, wider interval


def test_one_run_has_no_spread_and_bad_input_is_named():
    assert bootstrap_ci([3.0]) == Interval(3.0, 3.0, 3.0, 1)
    with pytest.raises(ValueError, match="scores: no runs"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="finite"):
        bootstrap_ci([1.0, np.nan])
    with pytest.raises(ValueError, match="tasks"):
        bootstrap_ci([1.0, 2.0, 3.0], tasks=["a", "b"])


def test_stratified_resampling_keeps_each_tasks_runs_within_the_task():
    # task a scores 0, task b scores 10: a stratified resample always has half of each,
    # so the mean never moves; an unstratified one does
    scores = np.array([0.0] * 5 + [10.0] * 5)
    tasks = ["a"] * 5 + ["b"] * 5
    strat = bootstrap_ci(scores, statistic=np.mean, tasks=tasks)
    assert strat.low == strat.high == 5.0
    plain = bootstrap_ci(scores, statistic=np.mean)
    assert plain.low < 5.0 < plain.high


def test_probability_of_improvement_by_hand():
    assert probability_of_improvement([3, 4, 5], [0, 1, 2]).estimate == 1.0
    assert probability_of_improvement([0, 1, 2], [3, 4, 5]).estimate == 0.0
    assert probability_of_improvement([1, 1], [1, 1]).estimate == 0.5
    # pairs: (2 vs 1) win, (2 vs 3) loss, (0 vs 1) loss, (0 vs 3) loss -> 1/4
    p = probability_of_improvement([2, 0], [1, 3])
    assert p.estimate == pytest.approx(0.25)
    assert 0.0 <= p.low <= p.estimate <= p.high <= 1.0
    assert probability_of_improvement([2, 0], [1, 3], seed=1) == probability_of_improvement(
        [2, 0], [1, 3], seed=1
    )


def test_intervals_overlap_when_they_share_a_value():
    assert Interval(1.0, 0.0, 2.0, 3).overlaps(Interval(3.0, 2.0, 4.0, 3))
    assert not Interval(1.0, 0.0, 1.9, 3).overlaps(Interval(3.0, 2.0, 4.0, 3))


def test_band_matches_the_pointwise_interval_and_degenerates_with_one_run():
    from ugvbench.report.stats import bootstrap_band

    x = np.random.default_rng(1).normal(size=(6, 4))
    est, low, high = bootstrap_band(x, seed=5)
    for j in range(4):
        i = bootstrap_ci(x[:, j], seed=5)
        assert (est[j], low[j], high[j]) == pytest.approx((i.estimate, i.low, i.high))
    one = bootstrap_band(x[:1])
    np.testing.assert_array_equal(one[1], x[0])
    with pytest.raises(ValueError, match="curves"):
        bootstrap_band(np.zeros(3))


def test_improvement_with_one_run_on_one_side():
    p = probability_of_improvement([2.0], [1.0, 3.0, 5.0], seed=1)
    assert p.estimate == pytest.approx(1 / 3) and 0.0 <= p.low <= p.estimate <= p.high <= 1.0


def test_improvement_across_tasks_is_the_mean_of_per_task_probabilities():
    from ugvbench.report.stats import probability_of_improvement_across_tasks as across

    better, worse = [5.0, 6.0, 7.0], [1.0, 2.0, 3.0]
    # task 1: X always above (1); task 2: X always below (0); mean 0.5
    p = across([better, worse], [worse, better], seed=2)
    assert p.estimate == 0.5 and p.low == p.high == 0.5  # no resample can change either task
    q = across([better, [1.0, 4.0]], [worse, [2.0, 3.0]], seed=2)
    assert q.estimate == pytest.approx((1.0 + 0.5) / 2)
    assert q.low < q.estimate < q.high and q == across(
        [better, [1.0, 4.0]], [worse, [2.0, 3.0]], seed=2
    )
    with pytest.raises(ValueError, match="same tasks"):
        across([better], [])
