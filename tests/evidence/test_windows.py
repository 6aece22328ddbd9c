"""Training tables in windows: the report's resolution, the bundle's content."""

import numpy as np
import pandas as pd
import pytest

from ugvbench.evidence.windows import (
    EPISODE_SPREADS,
    ROWS,
    compensated_window_means,
    window_ids,
    window_length,
    windowed_episodes,
    windowed_updates,
)
from ugvbench.experiment.store import TABLES, conform
from ugvbench.report.scores import loss_change, window_scores


def _episodes(run_id: str, n: int, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(
        {
            "episode": np.arange(n),
            "return": rng.normal(-50.0, 5.0, n) + np.arange(n) * 0.01,
            "comm_return": rng.normal(10.0, 1.0, n),
            "collisions": rng.integers(0, 5, n).astype(float),
            "hp_actor_lr": np.where(np.arange(n) < n // 3, 1e-4, 2e-4),
            "wall_s": np.arange(n) * 0.5 + 3.0,
        }
    )
    labels = {"experiment": "e", "scenario": "main", "algorithm": "ga-maddpg", "seed": seed}
    return conform(df, "episodes", {**labels, "run_id": run_id})


def test_window_length_is_a_five_hundredth_or_one():
    assert window_length(60_000, 500) == 120
    assert window_length(14_873, 250) == 59
    assert window_length(499, 500) == window_length(999, 500) == 1
    assert window_length(0, 500) == 1


def test_window_ids_cut_a_run_by_its_own_length_whatever_the_row_order():
    ids = window_ids(np.arange(1_000)[::-1], 500)
    assert ids[0] == 499 and ids[-1] == 0 and np.bincount(ids).tolist() == [2] * 500
    assert window_ids(np.arange(1_001), 500)[-1] == 500  # the last window one row long
    assert window_ids(np.arange(7), 500).tolist() == list(range(7))


def test_episode_windows_are_means_of_consecutive_episodes_and_keep_the_tenths():
    ep = pd.concat([_episodes("b", 6_000, 1), _episodes("a", 1_000, 2)], ignore_index=True)
    w = windowed_episodes(ep)
    # the store's columns, those a run writes (no BS metrics: this is a version-1 run's)
    stored = [c for c in TABLES["episodes"] if c in ep.columns]
    assert list(w.columns) == [*stored, ROWS, *EPISODE_SPREADS]
    assert list(w.run_id.unique()) == ["a", "b"]  # sorted by run, then window
    b, raw = w[w.run_id == "b"], ep[ep.run_id == "b"]
    assert len(b) == 500 and set(b[ROWS]) == {12}
    # the window's last episode, its mean, its last clock, its spread
    assert b.episode.iloc[0] == 11 and b.episode.iloc[-1] == 5_999
    assert b["return"].iloc[1] == pytest.approx(raw["return"].iloc[12:24].mean(), rel=1e-12)
    assert b["wall_s"].iloc[1] == raw["wall_s"].iloc[23]
    assert b["return_sd"].iloc[1] == pytest.approx(raw["return"].iloc[12:24].std(ddof=0))
    assert b["hp_actor_lr"].iloc[166] == pytest.approx((8 * 1e-4 + 4 * 2e-4) / 12)  # 1992-2003
    assert b["hp_alpha_lr"].isna().all()  # no value in a window stays missing
    assert w[w.run_id == "a"][ROWS].eq(2).all() and len(w[w.run_id == "a"]) == 500
    # the first and last tenths are whole windows: the same scores as from every episode
    for where in ("first", "last"):
        full = window_scores(ep, "return", where).set_index("run_id")["score"]
        windowed = window_scores(w, "return", where).set_index("run_id")["score"]
        assert np.allclose(full, windowed.reindex(full.index), rtol=1e-12)


def test_a_short_run_keeps_its_episodes_and_a_ragged_one_a_short_last_window():
    short = _episodes("s", 300)
    w = windowed_episodes(short)
    pd.testing.assert_frame_equal(w[short.columns], short.reset_index(drop=True))
    assert w[ROWS].eq(1).all() and w["return_sd"].eq(0.0).all()
    ragged = windowed_episodes(_episodes("r", 1_201))  # windows of 2, the last of one
    assert len(ragged) == 601 and ragged[ROWS].iloc[-1] == 1 and ragged.episode.iloc[-1] == 1_200


def test_a_runs_windows_do_not_depend_on_the_other_runs_of_the_table():
    """pandas sums a column by ``np.add.reduceat`` or, where the table's column holds a NaN, by
    compensated summation: another run's missing gene must not change this run's last bits."""
    alone = _episodes("a", 60_000, 3)
    other = _episodes("b", 60_000, 4).assign(hp_actor_lr=np.nan, **{"return": np.nan})
    both = windowed_episodes(pd.concat([other, alone], ignore_index=True))
    mine = both[both.run_id == "a"].reset_index(drop=True)
    pd.testing.assert_frame_equal(mine, windowed_episodes(alone), check_exact=True)
    # and the two sums do differ in the last bits: the compensated one is another number
    compensated = compensated_window_means(alone, "return")
    assert (compensated != mine["return"].to_numpy()).sum() > 100
    assert np.allclose(compensated, mine["return"], rtol=1e-14, atol=0)


def test_compensated_means_are_pandas_grouped_means_of_a_column_with_a_nan():
    run = _episodes("a", 60_000, 5)
    run["return"] = run["return"] * 10.0 ** np.random.default_rng(6).uniform(-4, 4, len(run))
    run.loc[[7, 70, 59_999], "return"] = np.nan  # skipped, as pandas skips them
    by_pandas = run.groupby(run["episode"] // 120)["return"].mean().to_numpy()
    assert np.array_equal(compensated_window_means(run, "return"), by_pandas)
    assert np.array_equal(windowed_episodes(run)["return"].to_numpy(), by_pandas)
    shuffled = run.sample(frac=1.0, random_state=0)  # episode order, not row order
    assert np.array_equal(compensated_window_means(shuffled, "return"), by_pandas)
    with pytest.raises(ValueError, match="one run"):
        compensated_window_means(pd.concat([run, _episodes("b", 10)]), "return")


def test_update_windows_are_per_agent_and_keep_the_transition_count():
    n, agents = 1_000, 3
    u, a = np.meshgrid(np.arange(n), np.arange(agents), indexing="ij")
    loss = 10.0 * np.exp(-u.ravel() / 300) + a.ravel()
    df = pd.DataFrame(
        {"update": u.ravel(), "agent": a.ravel(), "transitions": u.ravel() * 7, "critic_loss": loss}
    )
    labels = {"experiment": "e", "scenario": "main", "algorithm": "maddpg", "seed": 0}
    up = conform(df, "updates", {**labels, "run_id": "x"})
    w = windowed_updates(up)
    assert list(w.columns) == [*TABLES["updates"], ROWS]
    assert len(w) == 250 * agents and set(w[ROWS]) == {4}
    first = w[(w.agent == 2)].iloc[0]
    assert first["update"] == 3 and first["transitions"] == 21
    assert first["critic_loss"] == pytest.approx(loss[2::agents][:4].mean())
    # the loss change over the last tenths: windows of equal length give the per-step result
    full, windowed = loss_change(up)["score"].iloc[0], loss_change(w)["score"].iloc[0]
    assert windowed == pytest.approx(full, rel=1e-9)


def test_empty_tables_stay_empty_with_the_window_columns():
    empty = pd.DataFrame(columns=TABLES["episodes"])
    assert windowed_episodes(empty).empty
    assert ROWS in windowed_episodes(empty).columns
    assert windowed_updates(pd.DataFrame(columns=TABLES["updates"])).empty
