"""What every result figure draws with: the figure's types, its bands and reference lines.

A figure function takes the loaded :class:`~ugvbench.evidence.results.Results` and returns a
:class:`Drawing` (the figure and its caption), or raises :class:`MissingData` saying what it
lacks; a :class:`FigureEntry` names it in the report (file stem, title). Curves are the
interquartile mean (IQM) across seeds of a trailing mean, with a shaded 95% bootstrap band
(:mod:`ugvbench.report.curves`, whose :func:`curves` and :func:`learning_curve` this module
passes on, so that a study draws from here alone; :func:`draw_band`, captioned by
:func:`band_text`); the
reference policies, which never train, are lines (:func:`reference_levels`,
:func:`reference_lines`); intervals are bands with a tick (:func:`intervals_panel`).
:func:`return_comparison` is the figure of Fig. 6, 9 and 10 (every method's return over
training); :func:`gene_bins` bins GA-MADDPG's genes over gradient steps (its hyperparameters
figure and the fitness ablation's). The studies' figures are in
:mod:`ugvbench.report.studies`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.arena import panel_label
from ugvbench.report.curves import Curve, curves, learning_curve
from ugvbench.report.scores import window_scores
from ugvbench.report.stats import Interval, iqm
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "GA_BINS",
    "METRIC_LABELS",
    "REFERENCE_STYLES",
    "Curve",
    "Drawing",
    "FigureEntry",
    "MissingData",
    "band_text",
    "curves",
    "draw_band",
    "figure_legend",
    "gene_bins",
    "intervals_panel",
    "learning_curve",
    "method_curves",
    "need",
    "panel_label",
    "reference_levels",
    "reference_lines",
    "return_comparison",
    "seeds_text",
]

METRIC_LABELS = {
    "return": "return per episode",
    "comm_return": "communication return",
    "collisions": "collisions per episode",
    "outside": "outside times per episode",
    "critic_loss": "critic loss",
}


class MissingData(LookupError):
    """A figure has nothing to draw; the message says what is missing."""


@dataclass
class Drawing:
    """A drawn figure and its caption."""

    figure: Figure
    caption: str


@dataclass(frozen=True)
class FigureEntry:
    """One figure of the report: file stem, title and the function that draws it."""

    stem: str
    title: str
    draw: Callable[[Results], Drawing]


def need(results: Results, name: str) -> ExperimentResults:
    """Experiment ``name``'s results, or :class:`MissingData` saying why there are none."""
    if name not in results.experiments:
        raise MissingData(f"experiment {name} was not asked for")
    res = results.get(name)
    if res is None:
        raise MissingData(f"experiment {name} has no complete run")
    return res


def draw_band(ax: Axes, c: Curve, colour: str, label: str, bold: bool = False) -> None:
    """A curve's estimate as a line over its shaded 95% band (GA-MADDPG's ``bold``, on top)."""
    ax.fill_between(c.x, c.low, c.high, color=colour, alpha=0.18, lw=0, zorder=2 + bold)
    ax.plot(c.x, c.estimate, color=colour, lw=2.0 if bold else 1.2, label=label, zorder=3 + bold)


def seeds_text(cs: Sequence[Curve]) -> str:
    """``N seeds`` (or ``N-M seeds``) behind the curves ``cs``."""
    runs = sorted({c.runs for c in cs}) or [0]
    n = str(runs[0]) if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
    return f"{n} seed{'s' if runs[-1] > 1 else ''}"


def band_text(cs: Sequence[Curve], unit: str) -> str:
    """The caption's sentence on what the lines and bands of ``cs`` are."""
    windows = sorted({c.span for c in cs})
    w = (
        f"{windows[0]} {unit}"
        if len(windows) == 1
        else f"a fiftieth of each curve ({windows[0]}-{windows[-1]} {unit})"
    )
    return (
        f"Lines: IQM across {seeds_text(cs)} of a trailing mean over {w}; bands: 95% "
        "percentile bootstrap interval across seeds (none with one seed)."
    )


def method_curves(
    res: ExperimentResults, metric: str, methods: Sequence[str], variant: str | None = None
) -> list[Curve]:
    """Per method of ``methods``, its curve of a training-episode ``metric`` (of ``variant``)."""
    ep = res.episodes if variant is None else res.episodes[res.episodes.scenario == variant]
    return curves(ep, "algorithm", methods, "episode", metric)


#: Line styles of the reference policies (horizontal or vertical lines, never bands).
REFERENCE_STYLES = {
    "zero": "--",
    "random": ":",
    "scripted": "-.",
    "navigator-bs": (0, (5, 1)),
    "comm-seeker": (0, (3, 1, 1, 1, 1, 1)),
    "bs-away": (0, (1, 2)),
}


def reference_levels(res: ExperimentResults, scores: pd.DataFrame) -> dict[str, float]:
    """Per reference policy: the IQM over its runs of their ``scores`` (one per run, from
    :mod:`ugvbench.report.scores`)."""
    return {
        m: float(iqm(scores[scores.algorithm == m]["score"].to_numpy())) for m in res.references()
    }


def reference_lines(ax: Axes, levels: dict[str, float], vertical: bool = False) -> None:
    """The reference policies' ``levels`` as horizontal (or vertical) lines, in their colours
    and line styles, labelled "(reference)"."""
    for m, level in levels.items():
        line = ax.axvline if vertical else ax.axhline
        line(
            level,
            color=method_colour(m),
            ls=REFERENCE_STYLES.get(m, "--"),
            lw=1.0,
            label=f"{method_label(m)} (reference)",
        )


def figure_legend(fig: Figure, axes: Sequence[Axes], **kwargs: Any) -> None:
    """One legend for ``fig`` of what ``axes`` label, each label once (the first handle of
    it), with matplotlib's ``kwargs`` (``loc``, ``ncol``); none if nothing is labelled."""
    handles: dict[str, object] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    if handles:
        fig.legend(handles.values(), handles.keys(), **kwargs)


def intervals_panel(
    ax: Axes,
    ivs: Mapping[Any, Interval],
    names: Sequence[Any] | None = None,
    method: Callable[[Any], str] = str,
    label: Callable[[Any], str] | None = None,
) -> None:
    """One row per key of ``names`` (default: every key of ``ivs``, in order), top down: the
    95% interval as a band in the colour of ``method(key)``, the estimate as a tick; labelled
    ``label(key)`` (default: the method's name)."""
    names = list(ivs) if names is None else names
    for y, key in enumerate(names):
        i, m = ivs[key], method(key)
        ax.plot([i.low, i.high], [y, y], color=method_colour(m, y), lw=5, alpha=0.45)
        ax.plot([i.estimate], [y], "|", color="k", ms=12, mew=1.5)
    ticks = [label(key) if label else method_label(method(key)) for key in names]
    ax.set_yticks(range(len(names)), ticks)


def return_comparison(res: ExperimentResults, metric: str, title: str) -> Drawing:
    """Every learner's ``metric`` over training episodes, with the reference policies as
    horizontal lines (Fig. 6, 9 and 10)."""
    cs = method_curves(res, metric, res.learners())
    if not cs:
        raise MissingData(f"{res.name}: no training episodes")
    # a fixed policy's episodes are all alike: the mean over all of them
    levels = reference_levels(res, window_scores(res.episodes, metric, "last", 1.0))
    with style_context():
        fig = new_figure(figsize=(6.4, 3.4), layout="constrained")
        ax = fig.subplots()
        for k, c in enumerate(cs):
            draw_band(
                ax, c, method_colour(c.label, k), method_label(c.label), c.label == "ga-maddpg"
            )
        reference_lines(ax, levels)
        ax.set_xlabel("episode")
        ax.set_ylabel(METRIC_LABELS[metric])
        ax.set_title(title)
        ax.grid(alpha=0.3, lw=0.5)
        fig.legend(loc="outside right center")
    refs = (
        " Lines marked (reference): policies that never train, at the IQM over their runs of "
        "the mean over their episodes."
        if levels
        else ""
    )
    caption = f"{title}, {res.name} at the {res.scale} scale. {band_text(cs, 'episodes')}{refs}"
    return Drawing(fig, caption)


#: bins of gradient steps per line of the GA's gene figures
GA_BINS = 40


def gene_bins(steps: pd.DataFrame, column: str, log: bool) -> pd.DataFrame:
    """A gene over ``steps`` (rows sorted by ``update``) in :data:`GA_BINS` equal spans: the
    median step and the mean gene of each (geometric where ``log``: rates and tau)."""
    bins = np.minimum(np.arange(len(steps)) * GA_BINS // len(steps), GA_BINS - 1)
    values = np.log(steps[column]) if log else steps[column]
    frame = pd.DataFrame({"update": steps["update"], "value": values})
    per_bin = frame.groupby(bins).agg(update=("update", "median"), value=("value", "mean"))
    if log:
        per_bin["value"] = np.exp(per_bin["value"])
    return per_bin
