"""Training tables reduced to fixed windows: the resolution the report reads them at.

A paper-scale run stores 60,000 episode rows and about 60,000 update rows (one per gradient
step and agent), about 4.4 MB; the report's curves, first and last tenths and times to a level
need far fewer. :func:`windowed_episodes` and :func:`windowed_updates` cut each run's rows into
consecutive windows of ``rows // EPISODE_WINDOWS`` episodes or ``rows // UPDATE_WINDOWS``
gradient steps (:func:`window_length`; 500 and 250 windows where that divides, up to twice as
many otherwise, the last one shorter) and keep one row per window (and agent):

- ``episode`` / ``update``: the window's last index, so that ``max + 1`` is still the run's
  length and the first and last tenths of :func:`~ugvbench.report.scores.window_scores` are
  whole windows where the window length divides a tenth (60,000 episodes: windows of 120);
- every metric, loss and hyperparameter: the mean over the window (NaN where the window has
  none); ``transitions`` and ``wall_s`` (counts and clocks that only grow): the window's last;
- ``window_rows``: the rows the window holds; ``return_sd`` and ``comm_return_sd``: the
  population standard deviation of the two returns over the window (the spread the mean
  hides; a window of one episode has 0).

A run of at most that many rows keeps one row per window of one, its values unchanged. The
report reduces a full store with these functions and ``ugvbench export`` writes what they give,
so a report of the bundle and one of the store are made from the same numbers
(:mod:`ugvbench.evidence.bundle`).

Each run is reduced on its own, so that its windows are a function of its rows alone, as its
rows are of its spec and seed. Reduced in one table with other runs, they were not to the last
bit: pandas' grouped mean sums a column's windows by ``np.add.reduceat`` where the column holds
no NaN in the whole table and by compensated (Kahan) summation where it holds one, so a run's
``hp_actor_lr`` came out 1e-4 beside a run that has no such gene and 9.999999999999999e-05
alone. The runs bundled before each run was reduced on its own (``results/paper``'s first 78)
were reduced so; ``ugvbench verify`` accepts a column of theirs that equals the compensated
sum of the run's rows (:func:`compensated_window_means`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ugvbench.experiment.store import LABELS

__all__ = [
    "EPISODE_SPREADS",
    "EPISODE_WINDOWS",
    "UPDATE_WINDOWS",
    "WINDOWED",
    "compensated_window_means",
    "window_ids",
    "window_length",
    "windowed_episodes",
    "windowed_updates",
]

#: Episode windows per run (about): 120 episodes at the paper's 60,000, single episodes at the
#: small scale's 500.
EPISODE_WINDOWS = 500
#: Windows of gradient steps per run (about): 59 steps of MADDPG's 14,873 at the paper scale.
UPDATE_WINDOWS = 250
#: Columns whose window value is the last one (they only grow), not the mean.
LAST = ("transitions", "wall_s")
#: The spread columns a windowed episodes table adds: the returns'.
EPISODE_SPREADS = ("return_sd", "comm_return_sd")
#: The rows behind each window row.
ROWS = "window_rows"


def window_length(rows: int | np.ndarray, windows: int) -> int | np.ndarray:
    """Rows per window for a run of ``rows`` rows (or an array of runs' rows) cut into about
    ``windows``: ``rows // windows``, at least 1 (so at most ``2 windows - 1`` windows, the
    last one shorter)."""
    out = np.maximum(1, np.asarray(rows, dtype=np.int64) // windows)
    return int(out) if out.ndim == 0 else out


def window_ids(index: np.ndarray, windows: int) -> np.ndarray:
    """The window of each row of one run, from its ``index`` column (episode or gradient step):
    ``index // window_length(max + 1, windows)``."""
    return index // window_length(int(index.max()) + 1, windows)


def _reduce(
    df: pd.DataFrame,
    index: str,
    windows: int,
    keys: tuple[str, ...] = (),
    spreads: tuple[str, ...] = (),
) -> pd.DataFrame:
    """One row per run, ``keys`` and window of ``index`` (sorted so), the columns of ``df``
    then :data:`ROWS` and ``spreads``; each run reduced on its own (module doc)."""
    columns = [*df.columns, ROWS, *spreads]
    if df.empty:
        return pd.DataFrame({c: df[c] if c in df else pd.Series(dtype="float64") for c in columns})
    runs = [
        _reduce_run(run, index, windows, keys, spreads)
        for _, run in df.groupby("run_id", sort=True, observed=True)
    ]
    return pd.concat(runs, ignore_index=True)[columns]


def _reduce_run(
    df: pd.DataFrame, index: str, windows: int, keys: tuple[str, ...], spreads: tuple[str, ...]
) -> pd.DataFrame:
    """:func:`_reduce` of one run's rows."""
    labels = [c for c in LABELS if c in df.columns]
    values = [c for c in df.columns if c not in (*labels, *keys, index)]
    # one int64 key per (keys, window), ordered so
    key = np.zeros(len(df), dtype=np.int64)
    for k in keys:
        codes = df[k].to_numpy(dtype=np.int64)
        key = key * (int(codes.max()) + 1) + codes
    window = window_ids(df[index].to_numpy(dtype=np.int64), windows)
    key = key * (int(window.max()) + 1) + window
    grouped = df.groupby(key, sort=True)
    how = {c: "first" for c in (*labels, *keys) if c != index}
    how[index] = "max"
    how |= {c: "last" if c in LAST else "mean" for c in values}
    out = grouped.agg(how)
    out[ROWS] = grouped.size().astype("int64")
    for c in spreads:
        out[c] = grouped[c.removesuffix("_sd")].std(ddof=0)
    return out.reset_index(drop=True)


def compensated_window_means(episodes: pd.DataFrame, column: str) -> np.ndarray:
    """One run's windowed means of an episodes ``column`` by compensated (Kahan) summation in
    episode order, NaN skipped, as pandas' grouped mean sums a column that holds a NaN: the
    numbers of a bundle reduced in a table where another run's column held one (module doc).
    One value per window of :func:`windowed_episodes`."""
    if episodes["run_id"].nunique() != 1:
        raise ValueError("compensated_window_means takes the rows of one run")
    rows = episodes.sort_values("episode", kind="stable")
    window = window_ids(rows["episode"].to_numpy(dtype=np.int64), EPISODE_WINDOWS)
    values = rows[column].to_numpy(dtype=np.float64)
    starts = np.flatnonzero(np.r_[True, window[1:] != window[:-1]])
    sizes = np.diff(starts, append=len(values))
    total, compensation = np.zeros(len(starts)), np.zeros(len(starts))
    count = np.zeros(len(starts), dtype=np.int64)
    for i in range(int(sizes.max())):
        live = np.flatnonzero(sizes > i)
        value = values[starts[live] + i]
        real = ~np.isnan(value)
        live, value = live[real], value[real]
        y = value - compensation[live]
        t = total[live] + y
        c = t - total[live] - y
        compensation[live] = np.where(np.isnan(c), 0.0, c)  # an infinite value: no compensation
        total[live] = t
        count[live] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def windowed_episodes(episodes: pd.DataFrame) -> pd.DataFrame:
    """An episodes table (one row per training episode) reduced to windows (module doc)."""
    spreads = tuple(c for c in EPISODE_SPREADS if c.removesuffix("_sd") in episodes.columns)
    return _reduce(episodes, "episode", EPISODE_WINDOWS, spreads=spreads)


def windowed_updates(updates: pd.DataFrame) -> pd.DataFrame:
    """An updates table (one row per gradient step and agent) reduced to windows of gradient
    steps, per agent (module doc)."""
    return _reduce(updates, "update", UPDATE_WINDOWS, keys=("agent",))


#: The tables the report reads in windows, and the function that makes them.
WINDOWED = {"episodes": windowed_episodes, "updates": windowed_updates}
