"""Learning curves across seeds: smoothing, a common x grid, and the pointwise IQM with its
95% bootstrap band (the figures' lines and shaded bands).

A stored table holds one row per run and x (episode or update; several agents' rows at one
update are first averaged). Each run's curve is smoothed by a trailing mean of
:func:`smoothing_window` points, the runs are aligned on the x values they all share, at most
``points`` of them are kept evenly spaced, and :func:`~ugvbench.report.stats.bootstrap_band`
gives the IQM across runs with its interval (runs resampled whole).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ugvbench.report.stats import bootstrap_band

__all__ = ["Curve", "curves", "learning_curve", "smoothed", "smoothing_window"]

#: Points kept per curve (enough for a figure, few enough for a fast bootstrap).
POINTS = 200


def smoothing_window(length: int, parts: int = 50) -> int:
    """The trailing-mean window for a curve of ``length`` points: a ``parts``-th of it."""
    return max(1, round(length / parts))


def smoothed(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` points (fewer at the start), along the last axis."""
    x = np.asarray(values, dtype=np.float64)
    if window <= 1:
        return x.copy()
    c = np.cumsum(x, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    counts = np.minimum(np.arange(1, x.shape[-1] + 1), window)
    return out / counts


@dataclass(frozen=True)
class Curve:
    """One group's curve: x, the IQM across its runs and the 95% band."""

    label: str
    x: np.ndarray
    estimate: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: int
    window: int
    #: The x span of the trailing mean: ``window`` points times their spacing (episodes or
    #: gradient steps where the table is in windows, :mod:`ugvbench.evidence.windows`).
    span: int


def learning_curve(
    df: pd.DataFrame,
    x: str,
    y: str,
    label: str = "",
    window: int | None = None,
    points: int = POINTS,
    seed: int = 0,
) -> Curve | None:
    """The curve of ``y`` over ``x`` of the runs in ``df`` (None if there is nothing to draw).

    ``window``: trailing-mean points (default :func:`smoothing_window` of the curve length).
    Non-finite values are left out, and with them the x values that no longer all runs share.
    """
    finite = np.isfinite(df[y].to_numpy(dtype=np.float64, na_value=np.nan))
    data = df[finite]  # NaN (not logged) and inf (a diverged loss) are left out
    if data.empty:
        return None
    wide = data.groupby(["run_id", x])[y].mean().unstack(x).dropna(axis=1)
    if wide.shape[1] == 0:
        return None
    xs = wide.columns.to_numpy()
    w = smoothing_window(len(xs)) if window is None else max(1, int(window))
    values = smoothed(wide.to_numpy(), w)
    keep = np.unique(np.linspace(0, len(xs) - 1, min(points, len(xs))).round().astype(int))
    est, low, high = bootstrap_band(values[:, keep], seed=seed)
    spacing = int(np.median(np.diff(xs))) if len(xs) > 1 else 1
    return Curve(label, xs[keep], est, low, high, wide.shape[0], w, w * max(1, spacing))


def curves(
    df: pd.DataFrame,
    by: str,
    order: Sequence[str],
    x: str,
    y: str,
    window: int | None = None,
    points: int = POINTS,
    seed: int = 0,
) -> list[Curve]:
    """One :func:`learning_curve` per value of column ``by``, in ``order`` (absent ones skipped)."""
    out = []
    for value in order:
        c = learning_curve(df[df[by] == value], x, y, str(value), window, points, seed)
        if c is not None:
            out.append(c)
    return out
