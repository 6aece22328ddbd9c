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
(:mod:`ugvbench.report.bundle`).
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


def _reduce(
    df: pd.DataFrame,
    index: str,
    windows: int,
    keys: tuple[str, ...] = (),
    spreads: tuple[str, ...] = (),
) -> pd.DataFrame:
    """One row per run, ``keys`` and window of ``index`` (sorted so), the columns of ``df``
    then :data:`ROWS` and ``spreads``."""
    labels = [c for c in LABELS if c in df.columns]
    values = [c for c in df.columns if c not in (*labels, *keys, index)]
    columns = [*df.columns, ROWS, *spreads]
    if df.empty:
        return pd.DataFrame({c: df[c] if c in df else pd.Series(dtype="float64") for c in columns})
    run_code, runs = pd.factorize(df["run_id"], sort=True)
    index_values = df[index].to_numpy(dtype=np.int64)
    length = np.zeros(len(runs), dtype=np.int64)
    np.maximum.at(length, run_code, index_values + 1)
    step = window_length(length, windows)[run_code]
    # one int64 key per (run, keys, window), ordered so
    key = run_code.astype(np.int64)
    for k in keys:
        codes = df[k].to_numpy(dtype=np.int64)
        key = key * (int(codes.max()) + 1) + codes
    window = index_values // step
    key = key * (int(window.max()) + 1) + window
    grouped = df.groupby(key, sort=True)
    how = {c: "first" for c in (*labels, *keys) if c != index}
    how[index] = "max"
    how |= {c: "last" if c in LAST else "mean" for c in values}
    out = grouped.agg(how)
    out[ROWS] = grouped.size().astype("int64")
    for c in spreads:
        out[c] = grouped[c.removesuffix("_sd")].std(ddof=0)
    return out.reset_index(drop=True)[columns]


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
