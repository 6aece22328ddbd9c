"""generalisation-1 and generalisation-2: the paper's other two environments (4 UGVs and 7
obstacles; 2 UGVs and 3 obstacles), and every comparison's final performance side by side.

Figures: Fig. 9 and Fig. 10 (every method's return over training in each environment, the
reference policies as lines) and, beyond the paper, ``extra-final-performance``: per
environment (main-comparison and both generalisations) the final evaluation return's IQM
with 95% intervals and P(GA-MADDPG > method) (Agarwal et al. 2021), and a row pooling the
environments (min-max normalised, stratified bootstrap).

Claims (SPEC section 10): 5 GA-MADDPG ends highest in generalisation-1 (claim 1's test); 6
GA-MADDPG highest and MADDPG second in generalisation-2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import pandas as pd

from ugvbench.evidence.results import ExperimentResults, Results, trains
from ugvbench.report.claims import CheckResult, Claim, fmt_interval, highest, order_parts
from ugvbench.report.drawing import (
    Drawing,
    FigureEntry,
    MissingData,
    figure_legend,
    intervals_panel,
    need,
    panel_label,
    reference_levels,
    reference_lines,
    return_comparison,
)
from ugvbench.report.scores import final_scores, intervals, min_max_normalised
from ugvbench.report.stats import (
    Interval,
    bootstrap_ci,
    iqm,
    probability_of_improvement,
    probability_of_improvement_across_tasks,
)
from ugvbench.report.style import method_label, new_figure, style_context

__all__ = [
    "CLAIMS",
    "COMPARISONS",
    "EXTRAS",
    "FIGURES",
    "GENERALISATION_1",
    "GENERALISATION_2",
    "extra_final_performance",
    "fig09_generalisation_1",
    "fig10_generalisation_2",
]

GENERALISATION_1 = "generalisation-1"
GENERALISATION_2 = "generalisation-2"


# --- Fig. 9, 10 --------------------------------------------------------------------------------
def fig09_generalisation_1(results: Results) -> Drawing:
    """Fig. 9: return over episodes in generalisation environment 1 (4 UGVs, 7 obstacles)."""
    res = need(results, GENERALISATION_1)
    return return_comparison(res, "return", "Generalisation 1: 4 UGVs, 7 obstacles")


def fig10_generalisation_2(results: Results) -> Drawing:
    """Fig. 10: return over episodes in generalisation environment 2 (2 UGVs, 3 obstacles)."""
    res = need(results, GENERALISATION_2)
    return return_comparison(res, "return", "Generalisation 2: 2 UGVs, 3 obstacles")


# --- final performance (beyond the paper) ------------------------------------------------------
#: The comparisons the final-performance figure sets side by side.
COMPARISONS = ("main-comparison", GENERALISATION_1, GENERALISATION_2)


@dataclass(frozen=True)
class _Row:
    """One row of the final-performance figure: intervals per method and P(GA > method)."""

    title: str
    xlabel: str
    intervals: dict[str, Interval]
    improvement: dict[str, Interval]
    references: dict[str, float] = field(default_factory=dict)
    #: each method's targets covered at the end (mean over its final evaluations), of how many
    targets: dict[str, float] = field(default_factory=dict)
    n_targets: int | None = None

    def tick(self, method: str) -> str:
        """A method's label, with the targets it covers where known: does it solve the task?"""
        if method not in self.targets:
            return method_label(method)
        of = f"/{self.n_targets}" if self.n_targets is not None else ""
        return f"{method_label(method)}: {self.targets[method]:.1f}{of} targets"


def _final_rows(exps: Sequence[ExperimentResults]) -> list[_Row]:
    rows, per_task = [], []
    for res in exps:
        every = final_scores(res.evals).assign(experiment=res.name)
        scores = every[every.algorithm.isin(res.learners())]  # references are lines
        per_task.append(scores)
        base = scores[scores.algorithm == "ga-maddpg"]["score"].to_numpy()
        pois = {
            m: probability_of_improvement(base, g["score"].to_numpy())
            for m, g in scores.groupby("algorithm", observed=True)
            if m != "ga-maddpg" and base.size
        }
        refs = reference_levels(res, every)
        covered = final_scores(res.evals, "targets_covered").groupby("algorithm", observed=True)
        targets = {str(m): float(g["score"].mean()) for m, g in covered}
        rows.append(
            _Row(
                res.name,
                "final evaluation return",
                intervals(scores),
                pois,
                refs,
                targets,
                _targets_of(res),
            )
        )
    common = set.intersection(*(set(t.algorithm) for t in per_task))
    one_scale = len({res.scale for res in exps}) == 1  # never pool different budgets
    if len(per_task) > 1 and len(common) > 1 and one_scale:
        both = pd.concat(per_task, ignore_index=True)
        both = min_max_normalised(both[both.algorithm.isin(common)], by="experiment")
        ivs = {
            m: bootstrap_ci(g["score"].to_numpy(), iqm, tasks=g["experiment"].to_numpy())
            for m, g in both.groupby("algorithm", observed=True)
        }
        pois = {}
        if "ga-maddpg" in common:
            tasks = sorted(set(both.experiment))
            for m in sorted(common - {"ga-maddpg"}):
                x = [
                    both[(both.experiment == t) & (both.algorithm == "ga-maddpg")]["score"]
                    for t in tasks
                ]
                y = [both[(both.experiment == t) & (both.algorithm == m)]["score"] for t in tasks]
                pois[m] = probability_of_improvement_across_tasks(x, y)
        title = f"all {len(per_task)} environments, min-max normalised"
        rows.append(_Row(title, "normalised final return", ivs, pois))
    return rows


def _targets_of(res: ExperimentResults) -> int | None:
    """The number of targets of an experiment's scenario (from its runs' resolved config)."""
    found = {(m.get("resolved") or {}).get("env", {}).get("n_targets") for m in res.manifests} - {
        None
    }
    return int(found.pop()) if len(found) == 1 else None


def extra_final_performance(results: Results) -> Drawing:
    """Final evaluation return: IQM with 95% intervals, and P(GA-MADDPG > baseline), per
    environment and aggregated over the environments (stratified bootstrap)."""
    present = [results.get(n) for n in COMPARISONS]
    exps = [r for r in present if r is not None and not r.evals.empty]
    if not exps:
        raise MissingData("no evaluation of main-comparison or either generalisation")
    rows = _final_rows(exps)
    with style_context():
        fig = new_figure(figsize=(8.4, 2.4 * len(rows) + 0.4), layout="constrained")
        axes = fig.subplots(len(rows), 2, squeeze=False)
        for k, row in enumerate(rows):
            left, right = axes[k]
            names = sorted(row.intervals, key=lambda m: row.intervals[m].estimate)
            intervals_panel(left, row.intervals, names, label=row.tick)
            reference_lines(left, row.references, vertical=True)
            left.set_xlabel(f"{row.xlabel} (IQM, 95% CI)")
            left.set_title(f"({panel_label(2 * k)}) {row.title}")
            rivals = [m for m in names if m in row.improvement]
            if rivals:
                intervals_panel(right, row.improvement, rivals)
                right.axvline(0.5, color="0.4", ls="--", lw=0.8)
                right.set_xlim(-0.02, 1.02)
            else:
                right.text(0.5, 0.5, "no GA-MADDPG run", ha="center", transform=right.transAxes)
            right.set_xlabel("P(GA-MADDPG > method), 95% CI")
            right.set_title(f"({panel_label(2 * k + 1)}) probability of improvement")
            for ax in (left, right):
                ax.grid(alpha=0.3, lw=0.5, axis="x")
        # the reference lines, once (below the panels)
        figure_legend(fig, axes[:, 0], loc="outside lower center", ncol=3)
    n = sorted({i.n for row in rows[: len(exps)] for i in row.intervals.values()})
    aggregate = (
        " The last row pools the environments: each environment's scores are min-max "
        "normalised over its runs, the IQM interval is a bootstrap stratified by environment, "
        "and the probability of improvement is the mean over environments."
        if len(rows) > len(exps)
        else ""
    )
    refs = (
        " Vertical lines: the reference policies (which never train), at the IQM of their "
        "final evaluation return; they are left out of the pooled row (the report's tables "
        "'What the policies do' give their targets)."
        if any(row.references for row in rows)
        else ""
    )
    caption = (
        "Final performance in the manner of Agarwal et al. (2021): per method, the IQM over "
        "seeds of the mean return of the last evaluation round (deterministic policies, shared "
        "evaluation seeds), with a seeded 95% percentile bootstrap interval; right, the "
        "probability that a GA-MADDPG run scores above a run of each baseline, with its "
        "bootstrap interval (0.5: no difference). Beside each method: the targets its final "
        f"evaluations cover on average, of the scenario's.{aggregate}{refs} Seeds per method: "
        f"{'/'.join(map(str, n))}."
    )
    return Drawing(fig, caption)


# --- the claims --------------------------------------------------------------------------------
def _claim6(res: ExperimentResults) -> CheckResult:
    rivals = [m for m in res.expected_methods if m != "ga-maddpg" and trains(m)]
    parts, summary, missing, seeds = highest(res, "ga-maddpg")
    ivs = intervals(final_scores(res.evals))
    parts += order_parts(ivs, ["maddpg"], [m for m in rivals if m != "maddpg"])
    if "maddpg" in ivs:
        summary += f"; {method_label('maddpg')} {fmt_interval(ivs['maddpg'])}"
    return parts, summary, missing, seeds


CLAIMS: list[Claim] = [
    Claim(
        5,
        GENERALISATION_1,
        "GA-MADDPG highest (about -3000 vs at best -3300, Fig. 9)",
        lambda res: highest(res, "ga-maddpg"),  # claim 1's test
    ),
    Claim(
        6,
        GENERALISATION_2,
        "GA-MADDPG highest, MADDPG second (about 200 vs 150, Fig. 10)",
        _claim6,
    ),
]


#: The paper's figures of the generalisations, and the final performance over the comparisons.
FIGURES = [
    FigureEntry("fig09-generalisation-1", "Fig. 9: generalisation 1", fig09_generalisation_1),
    FigureEntry("fig10-generalisation-2", "Fig. 10: generalisation 2", fig10_generalisation_2),
]
EXTRAS = [FigureEntry("extra-final-performance", "Final performance", extra_final_performance)]
