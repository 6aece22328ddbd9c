"""Honest aggregate statistics of final performance (Agarwal et al. 2021, rliable), on scipy.

- :func:`iqm`: the interquartile mean, the mean of the middle 50% of runs
  (``scipy.stats.trim_mean`` with 25% cut at each end).
- :func:`bootstrap_ci`: a percentile bootstrap 95% interval of a statistic over runs
  (``scipy.stats.bootstrap``), stratified by task when runs come from several tasks: each
  resample draws, within every task, as many runs as that task has.
- :func:`probability_of_improvement`: P(X > Y) + P(X = Y) / 2 for a run of method X against one
  of method Y (the Mann-Whitney U statistic over all pairs), with its bootstrap interval.
- :func:`probability_of_improvement_across_tasks`: the mean over tasks of the per-task
  probability of improvement, with a bootstrap stratified by task (rliable's aggregate).
- :func:`bootstrap_band`: the statistic and its pointwise interval along a curve (runs x
  points), one vectorised bootstrap for the whole curve (the confidence bands of the figures).

Every bootstrap is seeded, so a report made twice from the same results is the same.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = [
    "Interval",
    "bootstrap_band",
    "bootstrap_ci",
    "iqm",
    "probability_of_improvement",
    "probability_of_improvement_across_tasks",
]

#: Bootstrap resamples (rliable uses 2,000 for intervals, 2,000 for improvement).
RESAMPLES = 2000


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval and the number of runs behind it."""

    estimate: float
    low: float
    high: float
    n: int

    def overlaps(self, other: Interval) -> bool:
        """Whether the two intervals share any value."""
        return self.low <= other.high and other.low <= self.high

    def text(self, spec: str = ".1f") -> str:
        """``estimate [low, high]``, each formatted by ``spec`` (the report's tables)."""
        return f"{self.estimate:{spec}} [{self.low:{spec}}, {self.high:{spec}}]"


def iqm(x: Sequence[float] | np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed at each end)."""
    return stats.trim_mean(np.asarray(x, dtype=np.float64), 0.25, axis=axis)


def _check(x: np.ndarray, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError(f"{what}: no runs")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{what}: scores must be finite")
    return x


def _scipy_percentile_ci(
    x: np.ndarray,
    statistic: Callable[..., np.ndarray | float],
    confidence: float,
    seed: int,
    axis: int = -1,
) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.stats.bootstrap``'s seeded percentile interval of ``statistic`` over ``axis``."""
    res = stats.bootstrap(
        (x,),
        statistic,
        n_resamples=RESAMPLES,
        confidence_level=confidence,
        method="percentile",
        random_state=np.random.default_rng(seed),
        vectorized=True,
        axis=axis,
    )
    return res.confidence_interval.low, res.confidence_interval.high


def _percentiles(draws: np.ndarray, confidence: float) -> tuple[float, float]:
    """The percentile interval of hand-made bootstrap ``draws``."""
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(draws, [alpha, 1.0 - alpha])
    return float(low), float(high)


def bootstrap_ci(
    scores: Sequence[float] | np.ndarray,
    statistic: Callable[..., np.ndarray | float] = iqm,
    tasks: Sequence[object] | None = None,
    confidence: float = 0.95,
    seed: int = 0,
) -> Interval:
    """The statistic of ``scores`` (one per run) with a percentile bootstrap interval.

    With ``tasks`` (one label per run), resampling is stratified: within each task. With a
    single run the interval is the point itself (there is nothing to resample).
    """
    x = _check(np.asarray(scores), "scores")
    estimate = float(statistic(x))
    if x.size == 1:
        return Interval(estimate, estimate, estimate, 1)
    if tasks is None:
        low, high = _scipy_percentile_ci(x, statistic, confidence, seed)
        return Interval(estimate, float(low), float(high), int(x.size))
    rng = np.random.default_rng(seed)
    labels = np.asarray(tasks)
    if labels.shape != x.shape:
        raise ValueError(f"tasks: need one label per score, got {labels.shape} for {x.shape}")
    groups = [x[labels == t] for t in np.unique(labels)]
    draws = np.empty(RESAMPLES)
    for k in range(RESAMPLES):
        sample = np.concatenate([g[rng.integers(0, g.size, g.size)] for g in groups])
        draws[k] = statistic(sample)
    low, high = _percentiles(draws, confidence)
    return Interval(estimate, low, high, int(x.size))


def bootstrap_band(
    curves: np.ndarray,
    statistic: Callable[..., np.ndarray] = iqm,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise statistic over runs of ``curves`` (runs, points) and its percentile bootstrap
    interval: (estimate, low, high), each shaped (points,). Runs are resampled whole, so every
    point of one resample uses the same runs. With one run the band is the curve itself."""
    x = np.asarray(curves, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"curves: expected (runs, points) with at least one run, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("curves: values must be finite")
    estimate = np.asarray(statistic(x, axis=0), dtype=np.float64)
    if x.shape[0] == 1:
        return estimate, estimate.copy(), estimate.copy()
    low, high = _scipy_percentile_ci(x, statistic, confidence, seed, axis=0)
    return estimate, np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)


def _poi(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over all pairs; vectorised over leading axes."""
    diff = np.expand_dims(x, -1) - np.expand_dims(y, -2)
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-1, -2))


def probability_of_improvement(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    seed: int = 0,
) -> Interval:
    """The probability that a run of X scores above a run of Y, with a bootstrap interval
    (both samples resampled independently; a sample of one run stays that run)."""
    return probability_of_improvement_across_tasks([x], [y], confidence, seed)


def probability_of_improvement_across_tasks(
    x: Sequence[Sequence[float] | np.ndarray],
    y: Sequence[Sequence[float] | np.ndarray],
    confidence: float = 0.95,
    seed: int = 0,
) -> Interval:
    """The mean over tasks of P(X > Y) (``x[t]``, ``y[t]``: the runs of each method on task
    t), with a percentile bootstrap that resamples each method's runs within each task."""
    if len(x) != len(y) or not x:
        raise ValueError(
            f"x, y: need the runs of both methods on the same tasks, got {len(x)}, {len(y)}"
        )
    xs = [_check(np.asarray(a), "x") for a in x]
    ys = [_check(np.asarray(b), "y") for b in y]
    estimate = float(np.mean([_poi(a, b) for a, b in zip(xs, ys, strict=True)]))
    rng = np.random.default_rng(seed)
    draws = np.zeros(RESAMPLES)
    for a, b in zip(xs, ys, strict=True):
        ra = a[rng.integers(0, a.size, (RESAMPLES, a.size))]
        rb = b[rng.integers(0, b.size, (RESAMPLES, b.size))]
        draws += _poi(ra, rb) / len(xs)
    low, high = _percentiles(draws, confidence)
    n = sum(a.size + b.size for a, b in zip(xs, ys, strict=True))
    return Interval(estimate, low, high, int(n))
