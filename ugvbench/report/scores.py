"""One number per run: the scores the claims and the final-performance figure compare.

Every function takes a stored table and returns one row per run with the label columns
(``scenario``, ``algorithm``, ``seed``, ``run_id``) and ``score``:

- :func:`final_scores`: the mean of a metric over the last evaluation round (deterministic
  policies on the evaluation seeds shared by every run and method); :func:`best_scores`: over
  the best round;
- :func:`window_scores`: the mean of a metric over the first or last tenth of training;
- :func:`episodes_to_threshold`: the first episode at which the smoothed training curve reaches
  a level (convergence speed); a run that never does scores its budget, ``reached`` False;
- :func:`loss_change`: the relative change of the critic loss between the last two tenths of
  the updates (near 0 when the loss has converged, paper Fig. 7);

and :func:`intervals` turns such a table into the IQM and 95% interval of each method;
:func:`min_max_normalised` puts the scores of several tasks on one [0, 1] scale.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ugvbench.report.curves import smoothed
from ugvbench.report.stats import Interval, bootstrap_ci, iqm

__all__ = [
    "RUN_LABELS",
    "best_scores",
    "episodes_to_threshold",
    "final_scores",
    "intervals",
    "loss_change",
    "min_max_normalised",
    "window_scores",
]

RUN_LABELS = ["scenario", "algorithm", "seed", "run_id"]


def _per_run(values: pd.Series) -> pd.DataFrame:
    return values.rename("score").reset_index()


def final_scores(evals: pd.DataFrame, metric: str = "return") -> pd.DataFrame:
    """Per run, the mean ``metric`` over its last evaluation round."""
    last = evals.groupby("run_id")["eval_round"].transform("max")
    final = evals[evals["eval_round"] == last]
    return _per_run(final.groupby(RUN_LABELS, observed=True)[metric].mean())


def best_scores(evals: pd.DataFrame, metric: str = "return") -> pd.DataFrame:
    """Per run, the largest mean ``metric`` of its evaluation rounds (EPyMARL's "maximum
    return", biased upwards by the maximum)."""
    rounds = evals.groupby([*RUN_LABELS, "eval_round"], observed=True)[metric].mean()
    return _per_run(rounds.groupby(level=RUN_LABELS, observed=True).max())


def _tenth(n: int, fraction: float) -> int:
    return max(1, math.ceil(fraction * n))


def window_scores(
    episodes: pd.DataFrame, metric: str, where: str = "last", fraction: float = 0.1
) -> pd.DataFrame:
    """Per run, the mean ``metric`` over the first or last ``fraction`` of its episodes."""
    if where not in ("first", "last"):
        raise ValueError(f"where: 'first' or 'last', got {where!r}")
    n = episodes.groupby("run_id")["episode"].transform("max") + 1
    k = n.map(lambda v: _tenth(int(v), fraction))
    inside = episodes["episode"] < k if where == "first" else episodes["episode"] >= n - k
    return _per_run(episodes[inside].groupby(RUN_LABELS, observed=True)[metric].mean())


def episodes_to_threshold(
    episodes: pd.DataFrame, threshold: float, window: int, metric: str = "return"
) -> pd.DataFrame:
    """Per run, the episode count at which the ``window``-episode trailing mean of ``metric``
    first reaches ``threshold`` (full windows only); ``reached`` is False (and the score the
    budget) if never. On a windowed table (:mod:`ugvbench.evidence.windows`: a row per window of
    episodes, ``episode`` its last) the trailing mean spans ``window`` episodes' worth of rows
    and the count is the hit row's last episode."""
    rows = []
    for labels, g in episodes.sort_values("episode").groupby(RUN_LABELS, observed=True):
        budget = int(g["episode"].iloc[-1]) + 1
        points = max(1, round(window * len(g) / budget))  # rows of the trailing mean
        curve = smoothed(g[metric].to_numpy(), points)
        first = min(points, len(curve)) - 1  # only full windows: one lucky episode is no level
        hit = np.flatnonzero(curve[first:] >= threshold) + first
        reached = hit.size > 0
        score = int(g["episode"].iloc[hit[0]]) + 1 if reached else budget
        rows.append(
            {**dict(zip(RUN_LABELS, labels, strict=True)), "score": score, "reached": reached}
        )
    return pd.DataFrame(rows, columns=[*RUN_LABELS, "score", "reached"])


def loss_change(updates: pd.DataFrame, fraction: float = 0.1) -> pd.DataFrame:
    """Per run, (mean critic loss of the last tenth of updates - that of the tenth before) /
    |the tenth before|, the loss first averaged over agents."""
    rows = []
    losses = updates.dropna(subset=["critic_loss"])
    for labels, g in losses.groupby(RUN_LABELS, observed=True):
        loss = g.groupby("update")["critic_loss"].mean().sort_index().to_numpy()
        k = _tenth(len(loss), fraction)
        if len(loss) < 2 * k:
            continue  # too few updates to compare two windows
        last, before = loss[-k:].mean(), loss[-2 * k : -k].mean()
        change = (last - before) / abs(before) if before != 0 else 0.0
        rows.append({**dict(zip(RUN_LABELS, labels, strict=True)), "score": float(change)})
    return pd.DataFrame(rows, columns=[*RUN_LABELS, "score"])


def intervals(scores: pd.DataFrame, by: str = "algorithm", seed: int = 0) -> dict[str, Interval]:
    """The IQM of ``score`` per value of ``by``, with its seeded 95% bootstrap interval."""
    return {
        str(k): bootstrap_ci(g["score"].to_numpy(), iqm, seed=seed)
        for k, g in scores.groupby(by, observed=True)
    }


def min_max_normalised(scores: pd.DataFrame, by: str = "experiment") -> pd.DataFrame:
    """``score`` mapped to [0, 1] within each value of ``by`` (task): 0 the worst run there,
    1 the best (every run 0.5 where all are equal). Returns must be normalised before they
    are aggregated across tasks, whose reward scales differ (SPEC 10)."""
    out = scores.copy()
    g = out.groupby(by, observed=True)["score"]
    lo, hi = g.transform("min"), g.transform("max")
    span = hi - lo
    out["score"] = np.where(span > 0, (out["score"] - lo) / span.where(span > 0, 1.0), 0.5)
    return out
