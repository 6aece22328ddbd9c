"""The study of any experiment, a user's own included: how its methods learn and where they end.

Per variant of the experiment (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice"; the statistics of :mod:`ugvbench.report.stats`, on scipy):

- **learning curves**: each method's evaluation return after each evaluation round (the mean
  over the round's deterministic episodes per run), the IQM across runs with its 95% bootstrap
  band; the reference policies (which never train) as horizontal lines;
- **final performance**: per method, the IQM and the mean of the runs' final evaluation
  return, each with its 95% percentile bootstrap interval;
- **probability of improvement**: for every pair of learners, P(a run of X scores above a run
  of Y), X the one ranked higher by IQM, with its bootstrap interval (0.5: no difference);
- **performance profile**: the fraction of runs whose final return exceeds tau, for every tau
  over the runs' range, with a 95% bootstrap band (runs resampled whole); a profile above
  another throughout dominates it stochastically.

:func:`findings` computes the numbers (typed, what tests assert on), once per report;
:func:`figure_entries` the figures' jobs for the report, drawn from those findings;
:func:`blocks` the report's section, its sentences written from the findings in one place
(:func:`summary`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import partial

import numpy as np
import pandas as pd

from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.document import Block, Paragraph, Table
from ugvbench.report.drawing import (
    Curve,
    Drawing,
    FigureEntry,
    MissingData,
    draw_band,
    figure_legend,
    intervals_panel,
    learning_curve,
    need,
    reference_lines,
)
from ugvbench.report.scores import final_scores
from ugvbench.report.stats import (
    Interval,
    bootstrap_band,
    bootstrap_ci,
    iqm,
    probability_of_improvement,
)
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "GenericFindings",
    "MethodScore",
    "Pair",
    "blocks",
    "figure_entries",
    "findings",
    "performance_profile",
    "summary",
]

#: Thresholds per performance profile.
PROFILE_POINTS = 101


@dataclass(frozen=True)
class MethodScore:
    """One learner's final evaluation return in one variant: IQM and mean with their 95%
    intervals, over its runs."""

    variant: str
    method: str
    iqm: Interval
    mean: Interval

    @property
    def runs(self) -> int:
        """The runs (seeds) behind the intervals."""
        return self.iqm.n


@dataclass(frozen=True)
class Pair:
    """P(a run of ``better`` scores above a run of ``worse``) in one variant, ``better`` the
    one of higher IQM."""

    variant: str
    better: str
    worse: str
    probability: Interval

    @property
    def clear(self) -> bool:
        """Whether the interval lies above 0.5: ``better`` is better beyond the noise."""
        return self.probability.low > 0.5


@dataclass(frozen=True)
class GenericFindings:
    """What the study of one experiment found, per variant."""

    experiment: str
    scale: str | None
    variants: list[str]
    scores: list[MethodScore]
    pairs: list[Pair]
    #: per (variant, reference policy): the IQM of its runs' final evaluation return
    references: dict[tuple[str, str], float]

    def ranked(self, variant: str) -> list[MethodScore]:
        """The learners of ``variant``, best IQM first."""
        return _ranked(s for s in self.scores if s.variant == variant)

    def pairs_of(self, variant: str) -> list[Pair]:
        """The pairs of learners of ``variant``, in ranking order."""
        return [p for p in self.pairs if p.variant == variant]

    def references_of(self, variant: str) -> dict[str, float]:
        """Per reference policy of ``variant``: its IQM final evaluation return."""
        return {r: v for (var, r), v in self.references.items() if var == variant}

    def best(self, variant: str) -> str | None:
        """The learner of highest IQM in ``variant`` (None without learners)."""
        ranked = self.ranked(variant)
        return ranked[0].method if ranked else None

    def pair(self, variant: str, a: str, b: str) -> Pair | None:
        """The pair of ``a`` and ``b`` in ``variant``, whichever ranks first."""
        for p in self.pairs:
            if p.variant == variant and {p.better, p.worse} == {a, b}:
                return p
        return None


def _ranked(scores: Iterable[MethodScore]) -> list[MethodScore]:
    """``scores`` best IQM first (ties by name)."""
    return sorted(scores, key=lambda s: (-s.iqm.estimate, s.method))


def _final(res: ExperimentResults, variant: str) -> pd.DataFrame:
    """One final score per run of ``variant`` (a variant with evaluations stored)."""
    return final_scores(res.evals[res.evals.scenario == variant])


def findings(res: ExperimentResults, seed: int = 0) -> GenericFindings:
    """The study's numbers for the experiment ``res`` (every bootstrap seeded by ``seed``)."""
    scores, pairs, refs = [], [], {}
    stored = set(res.evals["scenario"])
    order = [*res.expected_variants, *sorted(stored - set(res.expected_variants))]
    variants = [v for v in order if v in stored]
    for variant in variants:
        final = _final(res, variant)
        by = {str(m): g["score"].to_numpy() for m, g in final.groupby("algorithm", observed=True)}
        learners = [m for m in res.learners(variant) if m in by]
        for m in res.references(variant):
            if m in by:
                refs[variant, m] = float(iqm(by[m]))
        rows = [
            MethodScore(
                variant,
                m,
                bootstrap_ci(by[m], iqm, seed=seed),
                bootstrap_ci(by[m], np.mean, seed=seed),
            )
            for m in learners
        ]
        scores.extend(rows)
        ranked = _ranked(rows)
        for i, hi in enumerate(ranked):
            for lo in ranked[i + 1 :]:
                poi = probability_of_improvement(by[hi.method], by[lo.method], seed=seed)
                pairs.append(Pair(variant, hi.method, lo.method, poi))
    return GenericFindings(res.name, res.scale, variants, scores, pairs, refs)


def performance_profile(
    scores: np.ndarray, taus: np.ndarray, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fraction of ``scores`` (one per run) above each of ``taus``, with its pointwise 95%
    percentile bootstrap band (runs resampled whole): (fraction, low, high)."""
    above = (np.asarray(scores, dtype=np.float64)[:, None] > np.asarray(taus)[None, :]).astype(
        np.float64
    )
    return bootstrap_band(above, statistic=np.mean, seed=seed)


# --- figures ---------------------------------------------------------------------------------
def _panels(n: int, height: float = 3.0):
    fig = new_figure(figsize=(min(4.6 * n, 13.8) + 1.8, height), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    return fig, axes


def _legend(fig, axes) -> None:
    figure_legend(fig, axes, loc="outside right center")


def _study(
    results: Results, name: str, found: GenericFindings | None
) -> tuple[ExperimentResults, GenericFindings]:
    """Experiment ``name``'s results and findings (``found``, the report's, else computed)."""
    res = need(results, name)
    found = findings(res) if found is None else found
    if not found.variants:
        raise MissingData(f"{name}: no evaluation round stored")
    return res, found


def draw_learning_curves(
    results: Results, name: str, found: GenericFindings | None = None
) -> Drawing:
    """Evaluation return over training, per variant: IQM across runs with 95% bands."""
    res, found = _study(results, name, found)
    with style_context():
        fig, axes = _panels(len(found.variants))
        drawn: list[Curve] = []
        for ax, variant in zip(axes, found.variants, strict=True):
            evals = res.evals[res.evals.scenario == variant]
            for k, m in enumerate(res.learners(variant)):
                c = learning_curve(
                    evals[evals.algorithm == m], "after_episodes", "return", m, window=1
                )
                if c is not None:
                    draw_band(ax, c, method_colour(m, k), method_label(m))
                    drawn.append(c)
            reference_lines(ax, found.references_of(variant))
            ax.set_title(variant)
            ax.set_xlabel("episodes trained")
            ax.grid(alpha=0.3, lw=0.5)
        axes[0].set_ylabel("evaluation return")
        _legend(fig, axes)
    runs = sorted({c.runs for c in drawn}) or [0]
    caption = (
        f"Learning curves of {name} at the {res.scale} scale: after each evaluation round, the "
        "mean return of its deterministic episodes per run; lines the IQM across runs, bands "
        f"its 95% percentile bootstrap interval ({'/'.join(map(str, runs))} runs per method; "
        "none with one run); no smoothing. Horizontal lines: the reference policies, at the "
        "IQM of their final evaluation return."
    )
    return Drawing(fig, caption)


def draw_final_performance(
    results: Results, name: str, found: GenericFindings | None = None
) -> Drawing:
    """Final evaluation return per method and variant: IQM and mean with 95% intervals."""
    res, found = _study(results, name, found)
    with style_context():
        rows = len(found.variants)
        height = 0.45 * max(len(found.scores) / rows, 2) + 1.6 * rows
        fig = new_figure(figsize=(8.8, height), layout="constrained")
        axes = fig.subplots(rows, 2, squeeze=False)
        for (left, right), variant in zip(axes, found.variants, strict=True):
            ranked = found.ranked(variant)[::-1]  # best at the top
            for ax, what in ((left, "iqm"), (right, "mean")):
                ivs = {s.method: getattr(s, what) for s in ranked}
                intervals_panel(ax, ivs)
                ax.set_ylim(-0.6, max(len(ivs), 2) - 0.4)
                reference_lines(ax, found.references_of(variant), vertical=True)
                ax.set_title(f"{variant}: {'IQM' if what == 'iqm' else 'mean'}")
                ax.set_xlabel("final evaluation return (95% CI)")
                ax.grid(alpha=0.3, lw=0.5, axis="x")
        _legend(fig, axes[:, 0])
    caption = (
        f"Final performance of {name} at the {res.scale} scale: per method, the IQM (left) and "
        "the mean (right) over runs of the mean return of the last evaluation round, with "
        "seeded 95% percentile bootstrap intervals. Vertical lines: the reference policies."
    )
    return Drawing(fig, caption)


def draw_improvement(results: Results, name: str, found: GenericFindings | None = None) -> Drawing:
    """P(X > Y) for every pair of learners, per variant."""
    _, found = _study(results, name, found)
    if not found.pairs:
        raise MissingData(f"{name}: fewer than two learners with runs in every variant")
    with style_context():
        rows = len(found.variants)
        per = max(len(found.pairs_of(v)) for v in found.variants)
        height = 0.45 * max(per, 2) * rows + 1.0 * rows
        fig = new_figure(figsize=(7.2, height), layout="constrained")
        axes = fig.subplots(rows, 1, squeeze=False)[:, 0]
        for ax, variant in zip(axes, found.variants, strict=True):
            pairs = found.pairs_of(variant)[::-1]
            if not pairs:
                ax.text(0.5, 0.5, "fewer than two learners", ha="center", transform=ax.transAxes)
                continue
            ivs = {i: p.probability for i, p in enumerate(pairs)}
            intervals_panel(
                ax,
                ivs,
                method=lambda i, ps=pairs: ps[i].better,
                label=lambda i, ps=pairs: (
                    f"{method_label(ps[i].better)} > {method_label(ps[i].worse)}"
                ),
            )
            ax.axvline(0.5, color="0.4", ls="--", lw=0.8)
            ax.set_xlim(-0.02, 1.02)
            ax.set_title(variant)
            ax.set_xlabel("probability of improvement P(X > Y), 95% CI")
            ax.grid(alpha=0.3, lw=0.5, axis="x")
    caption = (
        f"Probability of improvement in {name}: for every pair of learners, the probability "
        "that a run of the one ranked higher by IQM (X) scores a higher final evaluation "
        "return than a run of the other (Y), ties counted half, with a seeded 95% bootstrap "
        "interval (both methods' runs resampled). An interval above 0.5: X is better beyond "
        "the seeds' noise."
    )
    return Drawing(fig, caption)


def draw_profiles(results: Results, name: str, found: GenericFindings | None = None) -> Drawing:
    """Performance profiles: the fraction of runs above each final return, per variant."""
    res, found = _study(results, name, found)
    with style_context():
        fig, axes = _panels(len(found.variants))
        for ax, variant in zip(axes, found.variants, strict=True):
            final = _final(res, variant)
            every = final["score"].to_numpy(dtype=np.float64)
            taus = np.linspace(every.min(), every.max(), PROFILE_POINTS)
            for k, m in enumerate(res.learners(variant)):
                x = final[final.algorithm == m]["score"].to_numpy(dtype=np.float64)
                if x.size == 0:
                    continue
                est, low, high = performance_profile(x, taus)
                curve = Curve(m, taus, est, low, high, int(x.size), 1, 1)
                draw_band(ax, curve, method_colour(m, k), method_label(m))
            reference_lines(ax, found.references_of(variant), vertical=True)
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(variant)
            ax.set_xlabel("final evaluation return tau")
            ax.grid(alpha=0.3, lw=0.5)
        axes[0].set_ylabel("fraction of runs above tau")
        _legend(fig, axes)
    caption = (
        f"Performance profiles of {name} (Agarwal et al. 2021): the fraction of a method's "
        "runs whose final evaluation return exceeds tau, with a 95% bootstrap band (runs "
        "resampled whole). A profile above another for every tau dominates it. Vertical lines: "
        "the reference policies."
    )
    return Drawing(fig, caption)


#: The study's figures: (file stem suffix, title, drawer).
FIGURES = (
    ("learning-curves", "learning curves", draw_learning_curves),
    ("final-performance", "final performance", draw_final_performance),
    ("improvement", "probability of improvement", draw_improvement),
    ("performance-profiles", "performance profiles", draw_profiles),
)


def figure_entries(name: str, found: GenericFindings | None = None) -> list[FigureEntry]:
    """The report's figure jobs of experiment ``name``'s study (stems ``NAME-<figure>``), each
    drawn from the findings ``found`` (the report computes them once; None: each figure
    computes them)."""
    return [
        FigureEntry(f"{name}-{stem}", f"{name}: {title}", partial(draw, name=name, found=found))
        for stem, title, draw in FIGURES
    ]


# --- the report's section --------------------------------------------------------------------
def _iv(i: Interval) -> str:
    return i.text(".2f") if i.n > 1 else f"{i.estimate:.2f}"


def summary(found: GenericFindings) -> list[str]:
    """One sentence per variant, written from the findings: the best learner and whether it
    is better than the next beyond the noise."""
    out = []
    for variant in found.variants:
        ranked = found.ranked(variant)
        if not ranked:
            out.append(f"{variant}: no learner has a final evaluation.")
            continue
        top = ranked[0]
        head = (
            f"{variant}: {method_label(top.method)} ranks first, IQM {_iv(top.iqm)} over "
            f"{top.runs} run{'s' if top.runs > 1 else ''}"
        )
        if len(ranked) == 1:
            out.append(head + "; it is the only learner.")
            continue
        second = ranked[1]
        pair = found.pair(variant, top.method, second.method)
        assert pair is not None  # every ranked pair is computed
        if min(top.runs, second.runs) < 2:
            verdict = "one run of either cannot tell them apart"
        elif pair.clear:
            verdict = "better beyond the seeds' noise"
        else:
            verdict = "not better beyond the seeds' noise"
        out.append(
            f"{head}; against {method_label(second.method)}, P(X > Y) "
            f"{_iv(pair.probability)}: {verdict}."
        )
    return out


def blocks(found: GenericFindings) -> list[Block]:
    """The report's section of the study: its sentences and one table per variant."""
    out: list[Block] = [
        Paragraph(
            f"{found.experiment} at the {found.scale} scale, read by the generic study "
            "(learning curves, final-performance intervals, probability of improvement, "
            "performance profiles; Agarwal et al. 2021). " + " ".join(summary(found))
        )
    ]
    for variant in found.variants:
        ranked = found.ranked(variant)
        best = ranked[0].method if ranked else None
        rows = []
        for s in ranked:
            pair = found.pair(variant, best, s.method) if best and s.method != best else None
            rows.append(
                [
                    method_label(s.method),
                    str(s.runs),
                    _iv(s.iqm),
                    _iv(s.mean),
                    _iv(pair.probability) if pair else "",
                ]
            )
        for m, level in sorted(found.references_of(variant).items()):
            rows.append([f"{method_label(m)} (reference)", "", f"{level:.2f}", "", ""])
        header = [
            "method",
            "runs",
            "IQM [95% CI]",
            "mean [95% CI]",
            f"P({method_label(best)} > method)" if best else "P(best > method)",
        ]
        out.append(Paragraph(f"{variant}: final evaluation return per method."))
        out.append(Table(header, rows))
    return out
