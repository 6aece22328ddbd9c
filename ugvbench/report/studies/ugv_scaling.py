"""ugv-scaling (issue 17): does GA-MADDPG keep its lead as the number of UGVs grows?

The paper says its approach avoids local optima "while increasing the number of agents" but
trains 2, 3 and 4 UGVs only (generalisation-2, main, generalisation-1: targets = UGVs, obstacles
= 2 x UGVs - 1). ``experiments/ugv-scaling.toml`` adds 6 and 8 UGVs by the same rule for
GA-MADDPG and MADDPG; :func:`scaling_results` reads 2-4 UGVs from the paper's three
experiments (their runs of the two methods and of the study's seeds, where stored at the
study's scale and budget) and merges them with the study's as one experiment whose variants are
the numbers of UGVs; a source or variant that gives no point is named as missing.

:data:`SCALING_CLAIM` (claim 11) is "GA-MADDPG ends above MADDPG at every number of UGVs", by
the report's rule; :func:`extra_ugv_scaling` draws the final return per UGV and the wall time
per run against the number of UGVs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ugvbench.evidence.results import ExperimentResults, Results, merged
from ugvbench.report.claims import CheckResult, Claim, Part, Verdict, above, fmt_interval
from ugvbench.report.drawing import Drawing, FigureEntry, MissingData, need
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "EXTRAS",
    "SCALING",
    "SCALING_CLAIM",
    "SOURCES",
    "extra_ugv_scaling",
    "scaling_results",
    "sizes",
]

SCALING = "ugv-scaling"
#: The paper's experiments that give the study its smaller teams.
SOURCES = ("generalisation-2", "main-comparison", "generalisation-1")


def _ugvs_of(manifest: dict) -> int:
    return int(manifest["resolved"]["env"]["n_ugvs"])


def _n_ugvs(res: ExperimentResults) -> int:
    """The number of UGVs the runs were trained with (from their manifests)."""
    counts = {_ugvs_of(m) for m in res.manifests}
    if len(counts) != 1:
        raise ValueError(f"{res.name}: runs of {sorted(counts)} UGVs in one setting")
    return counts.pop()


def scaling_results(results: Results) -> ExperimentResults | None:
    """The study's runs and the paper's scenarios' runs of its methods as one experiment,
    a variant per number of UGVs (labelled ``N UGVs (source)``, in increasing N); what gives
    no point is an expected variant without runs (``source: not stored ...``). None without
    the study."""
    res = results.get(SCALING)
    if res is None:
        return None
    parts: list[tuple[int, str, ExperimentResults]] = []
    absent = []
    seeds = res.seed_count()  # the paper's scenarios have more: as many as the study's
    for name in SOURCES:
        src = results.get(name)
        if src is None:
            absent.append(f"{name} (no complete run)")
        elif why := src.mismatch(res):
            absent.append(f"{name} ({why})")
        elif (chosen := src.select(methods=res.expected_methods, seeds=seeds)).available:
            parts.append((_n_ugvs(chosen), name, chosen))
        else:
            absent.append(f"{name} (no run of {', '.join(res.expected_methods)})")
    stored = {m["scenario"] for m in res.manifests}
    for v in res.expected_variants:
        if v in stored:
            chosen = res.select(variants=[v], seeds=seeds)
            parts.append((_n_ugvs(chosen), v, chosen))
        else:
            absent.append(f"variant {v}")
    parts.sort(key=lambda p: p[0])
    return merged(SCALING, {f"{n} UGVs ({source})": r for n, source, r in parts}, absent)


def sizes(res: ExperimentResults) -> dict[str, int]:
    """Variant label -> number of UGVs, for the variants of a :func:`scaling_results`
    experiment that have runs (:func:`scaling_results` checked that each is one size)."""
    return {m["scenario"]: _ugvs_of(m) for m in res.manifests}


def _claim11(res: ExperimentResults) -> CheckResult:
    """GA-MADDPG's final evaluation return above MADDPG's at each number of UGVs."""
    scores = final_scores(res.evals)
    parts, seeds, missing = [], {}, []
    present = set(sizes(res))
    for v in res.expected_variants:
        if v not in present:  # a source or variant that gives no point, with why
            missing.append(v)
            continue
        ivs = intervals(scores[scores.scenario == v])
        for m in ("ga-maddpg", "maddpg"):
            if m in ivs:
                seeds[f"{m} ({v})"] = ivs[m].n
            else:
                missing.append(f"{m} at {v}")
        if "ga-maddpg" in ivs and "maddpg" in ivs:
            a, b = ivs["ga-maddpg"], ivs["maddpg"]
            verdict = above(a, b)
            parts.append(
                Part(
                    f"{v}: GA-MADDPG above MADDPG",
                    verdict,
                    f"{fmt_interval(a)} vs {fmt_interval(b)}",
                )
            )
    held = sum(p.verdict is Verdict.SUPPORTED for p in parts)
    summary = f"GA-MADDPG above MADDPG with separated intervals at {held} of {len(parts)} sizes"
    return parts, summary, missing, seeds


#: Claim 11: the paper's statement about more agents, over 2-8 UGVs.
SCALING_CLAIM = Claim(
    11,
    SCALING,
    "(Section 5) The approach avoids local optima as the number of agents grows: GA-MADDPG "
    "ends above MADDPG with 2, 3, 4, 6 and 8 UGVs",
    _claim11,
    gather=scaling_results,
)


def extra_ugv_scaling(results: Results) -> Drawing:
    """(a) final evaluation return per UGV against the number of UGVs (IQM over seeds, 95%
    intervals); (b) wall time per run against the number of UGVs (each run, and the median)."""
    need(results, SCALING)
    res = scaling_results(results)
    if res is None or not res.available:
        raise MissingData(f"{SCALING}: no complete run")
    n_of = sizes(res)
    scores = final_scores(res.evals)
    scores["score"] = scores["score"] / scores["scenario"].map(n_of)
    with style_context():
        fig = new_figure(figsize=(9.0, 3.2), layout="constrained")
        left, right = fig.subplots(1, 2)
        runs = pd.DataFrame(
            {
                "algorithm": [r["algorithm"] for r in res.manifests],
                "n": [n_of[r["scenario"]] for r in res.manifests],
                "minutes": [float(r["timing"].get("total_s", np.nan)) / 60 for r in res.manifests],
            }
        )
        for k, m in enumerate(res.expected_methods):
            offset = 0.08 * (k - (len(res.expected_methods) - 1) / 2)
            ivs = intervals(scores[scores.algorithm == m], by="scenario")
            at = [v for v in n_of if v in ivs]
            est = [ivs[v].estimate for v in at]
            left.errorbar(
                [n_of[v] + offset for v in at],
                est,
                yerr=[
                    [e - ivs[v].low for v, e in zip(at, est, strict=True)],
                    [ivs[v].high - e for v, e in zip(at, est, strict=True)],
                ],
                fmt="o-",
                color=method_colour(m),
                capsize=3,
                label=method_label(m),
                lw=2.0 if m == "ga-maddpg" else 1.2,
            )
            mine = runs[runs.algorithm == m]
            right.plot(mine.n + offset, mine.minutes, "o", color=method_colour(m), alpha=0.35, ms=4)
            med = mine.groupby("n")["minutes"].median()
            if not med.empty:
                right.plot(
                    med.index + offset, med, "-", color=method_colour(m), label=method_label(m)
                )
        ticks = sorted(set(n_of.values()))
        for ax in (left, right):
            ax.set_xticks(ticks)
            ax.set_xlabel("UGVs (= targets; obstacles 2 x UGVs - 1)")
            ax.grid(alpha=0.3, lw=0.5)
        left.set_ylabel("final evaluation return per UGV")
        left.set_title("(a) return per UGV (IQM, 95% CI)")
        right.set_ylabel("wall time per run (minutes)")
        right.set_title("(b) cost per run")
        left.legend(fontsize=7)
    seeds = sorted({int(g.run_id.nunique()) for _, g in scores.groupby(["scenario", "algorithm"])})
    used = {v.split("(")[-1].rstrip(")") for v in n_of}
    sources = ", ".join([SCALING, *(s for s in SOURCES if s in used)])
    caption = (
        f"{SCALING} at the {res.scale} scale, with the paper's scenarios where stored at the "
        f"same scale and budget (read from: {sources}): (a) the final evaluation return divided "
        "by the number of UGVs (the team reward sums over UGVs and targets), IQM over seeds "
        "with seeded 95% bootstrap intervals; (b) each run's wall time as recorded in its "
        "manifest (one worker per core; other load on the machine not controlled), and the "
        f"median per size. Seeds per point: {'/'.join(map(str, seeds))}."
    )
    return Drawing(fig, caption)


#: The study's figure (beyond the paper).
EXTRAS = [FigureEntry("extra-ugv-scaling", "More UGVs", extra_ugv_scaling)]
