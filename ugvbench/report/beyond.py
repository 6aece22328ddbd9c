"""Beyond the paper (issue 17): the experiments a reviewer would ask for, their figures and the
claims rows they decide, by the report's verdict rule: the fitness ablation (here), the reward
weights (:mod:`ugvbench.report.sensitivity`) and the number of UGVs
(:mod:`ugvbench.report.scaling`, claim 11).

``ga-ablation`` (``experiments/ga-ablation.toml``): GA-MADDPG's genome under four controllers on
``main``, the paper's update-contribution fitness, a return fitness (PBT-style), the frozen
Table 1 genome (MADDPG itself) and random search. :func:`extra_ga_ablation` draws the return of
each over training with main-comparison's reference policies, and the critic learning rate each
controller chose; :data:`BEYOND_CLAIMS` are "the update fitness ends above the return fitness"
and "above the frozen genome" (final evaluation returns, compared across variants).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from ugvbench.algos.registry import ALGORITHMS
from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.evidence.verify import compare_rows
from ugvbench.experiment.store import LABELS
from ugvbench.report.claims import (
    CheckResult,
    Claim,
    ClaimResult,
    Part,
    above,
    check_claim,
    fmt_interval,
)
from ugvbench.report.curves import curves
from ugvbench.report.figures import (
    GA_BINS,
    METRIC_LABELS,
    REFERENCE_STYLES,
    Drawing,
    FigureEntry,
    MissingData,
    band_text,
    draw_band,
    gene_bins,
    need,
    reference_levels,
)
from ugvbench.report.scaling import SCALING_CLAIM, extra_ugv_scaling
from ugvbench.report.scores import final_scores, intervals, window_scores
from ugvbench.report.sensitivity import extra_reward_sensitivity
from ugvbench.report.style import SERIES, method_colour, method_label, new_figure, style_context

__all__ = [
    "ABLATION",
    "BEYOND_CLAIMS",
    "BEYOND_FIGURES",
    "CONTROLLERS",
    "check_beyond",
    "frozen_genome_check",
]

ABLATION = "ga-ablation"
#: The ablation's variants (the genome's controllers) and their labels, in the figure's order.
CONTROLLERS = {
    "update-fitness": "update fitness (the paper's)",
    "return-fitness": "return fitness (PBT-style)",
    "frozen-genome": "frozen genome (MADDPG)",
    "random-search": "random search",
}


def _colour(variant: str) -> str:
    """GA-MADDPG's colour for the paper's controller, the series' for the others."""
    if variant == "update-fitness":
        return method_colour("ga-maddpg")
    return SERIES[list(CONTROLLERS).index(variant) % len(SERIES)]


def _main_references(results: Results, scale: str | None) -> dict[str, float]:
    """main-comparison's reference policies at ``scale`` (the same scenario and budget): the
    IQM over their runs of the mean return over their episodes."""
    main = results.get("main-comparison")
    if main is None or main.scale != scale:
        return {}
    return reference_levels(main, window_scores(main.episodes, "return", "last", 1.0))


def extra_ga_ablation(results: Results) -> Drawing:
    """(a) return over episodes per controller, with the reference policies; (b) the critic
    learning rate in force over gradient steps per controller (geometric mean per bin over
    the steps of all seeds)."""
    res = need(results, ABLATION)
    variants = [v for v in CONTROLLERS if v in set(res.episodes.scenario)]
    cs = curves(res.episodes, "scenario", variants, "episode", "return")
    if not cs:
        raise MissingData(f"{ABLATION}: no training episodes")
    levels = _main_references(results, res.scale)
    up = res.updates[res.updates.agent == 0]
    with style_context():
        fig = new_figure(figsize=(9.0, 3.2), layout="constrained")
        left, right = fig.subplots(1, 2)
        for c in cs:
            draw_band(left, c, _colour(c.label), CONTROLLERS[c.label], c.label == "update-fitness")
        for m, level in levels.items():
            style = REFERENCE_STYLES.get(m, "--")
            label = f"{method_label(m)} (reference)"
            left.axhline(level, color=method_colour(m), ls=style, lw=1.0, label=label)
        left.set_xlabel("episode")
        left.set_ylabel(METRIC_LABELS["return"])
        left.set_title("(a) return")
        for v in variants:
            g = up[up.scenario == v].sort_values("update")
            if g.empty:
                continue
            per_bin = gene_bins(g, "hp_critic_lr", log=True)
            right.plot(per_bin["update"], per_bin["value"], color=_colour(v), lw=1.2)
        right.set_yscale("log")
        right.set_xlabel("gradient step")
        right.set_title("(b) critic learning rate in force")
        for ax in (left, right):
            ax.grid(alpha=0.3, lw=0.5)
        fig.legend(*left.get_legend_handles_labels(), loc="outside right center")
    refs = " Reference lines: main-comparison's policies that never train." if levels else ""
    caption = (
        f"GA-MADDPG's genome under four controllers, {ABLATION} at the {res.scale} scale: (a) "
        f"return over training, {band_text(cs, 'episodes')}{refs} (b) The critic learning rate "
        "in force, geometric mean over each of "
        f"{GA_BINS} spans of gradient steps (all seeds)."
    )
    return Drawing(fig, caption)


def _variant_above(res: ExperimentResults, rival: str) -> CheckResult:
    """The update fitness's final evaluation return above ``rival``'s (variants compared)."""
    scores = final_scores(res.evals)
    ivs = intervals(scores, by="scenario")
    best = "update-fitness"
    missing = [f"variant {v}" for v in (best, rival) if v not in ivs]
    parts = []
    if not missing:
        verdict = above(ivs[best], ivs[rival])
        numbers = f"{fmt_interval(ivs[best])} vs {fmt_interval(ivs[rival])}"
        parts.append(Part(f"{CONTROLLERS[best]} above {CONTROLLERS[rival]}", verdict, numbers))
    summary = "; ".join(
        f"{CONTROLLERS[v]} {fmt_interval(ivs[v])}" for v in (best, rival) if v in ivs
    )
    counts = scores.groupby("scenario", observed=True)["run_id"].nunique()
    seeds = {v: int(counts[v]) for v in (best, rival) if v in counts}
    return parts, summary or "missing", missing, seeds


#: Claims the paper implies but never tests, numbered after its eight.
BEYOND_CLAIMS: list[Claim] = [
    Claim(
        9,
        ABLATION,
        "(implied, Sections 3.4-3.5) Weighting genomes by the update contribution ends above a "
        "reward-based (return) fitness",
        lambda res: _variant_above(res, "return-fitness"),
    ),
    Claim(
        10,
        ABLATION,
        "(implied) The genetic control ends above no control: the frozen Table 1 genome, i.e. "
        "MADDPG",
        lambda res: _variant_above(res, "frozen-genome"),
    ),
    SCALING_CLAIM,
]

BEYOND_FIGURES = [
    FigureEntry("extra-ga-ablation", "GA-MADDPG's fitness ablation", extra_ga_ablation),
    FigureEntry(
        "extra-reward-sensitivity", "Ranks under other reward weights", extra_reward_sensitivity
    ),
    FigureEntry("extra-ugv-scaling", "More UGVs", extra_ugv_scaling),
]


def _same_run_but_the_method(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two runs' configs are equal but for the method and the GA's own settings (the
    overrides MADDPG's config does not have: the fitness, the population's cadence)."""
    maddpg = {f.name for f in fields(ALGORITHMS["maddpg"].config)}

    def rest(m: dict[str, Any]) -> dict[str, Any]:
        cfg = dict(m["run_config"])
        cfg.pop("algorithm", None)
        cfg["algo_overrides"] = {
            k: v for k, v in cfg.get("algo_overrides", {}).items() if k in maddpg
        }
        return cfg

    return rest(a) == rest(b)


def frozen_genome_check(results: Results) -> str | None:
    """The frozen genome is MADDPG (docs/algorithms.md, GA-MADDPG): each frozen-genome run of
    the ablation against main-comparison's MADDPG run of its seed, where both are stored at
    one scale with configs equal but for the method; equal when their evaluations and final
    paths are equal in every column but the labels (:func:`~ugvbench.evidence.verify.compare_rows`)
    and their policies' files have one sha256.
    ``None`` when no such pair is stored."""
    res, main = results.get(ABLATION), results.get("main-comparison")
    if res is None or main is None or res.scale != main.scale:
        return None
    frozen = {m["seed"]: m for m in res.manifests if m["scenario"] == "frozen-genome"}
    maddpg = {m["seed"]: m for m in main.manifests if m["algorithm"] == "maddpg"}
    pairs = {
        s: (frozen[s], maddpg[s])
        for s in sorted(set(frozen) & set(maddpg))
        if _same_run_but_the_method(frozen[s], maddpg[s])
    }
    if not pairs:
        return None
    differ = []
    for seed, (f, m) in pairs.items():
        same = all(
            compare_rows(
                table,
                res.tables[table][res.tables[table].run_id == f["run_id"]],
                main.tables[table][main.tables[table].run_id == m["run_id"]],
                aside=LABELS,
            ).equal
            for table in ("evals", "trajectories")
        )
        sha = [x.get("files", {}).get("policies", {}).get("sha256") for x in (f, m)]
        if not (same and sha[0] is not None and sha[0] == sha[1]):
            differ.append(seed)
    seeds = ", ".join(str(s) for s in pairs)
    if not differ:
        return (
            f"The frozen genome is MADDPG: its runs at seeds {seeds} equal main-comparison's "
            "MADDPG runs of those seeds bit for bit (evaluations and final paths in every "
            "column, the policies' files by sha256)."
        )
    return (
        f"The frozen genome differs from MADDPG at seeds {', '.join(map(str, differ))} (of "
        f"seeds {seeds} compared): its runs should equal main-comparison's MADDPG runs of those "
        "seeds bit for bit (docs/algorithms.md, GA-MADDPG); a defect to report."
    )


def check_beyond(results: Results) -> list[ClaimResult]:
    """The claims of :data:`BEYOND_CLAIMS`, by the report's verdict rule."""
    return [check_claim(c, results) for c in BEYOND_CLAIMS]
