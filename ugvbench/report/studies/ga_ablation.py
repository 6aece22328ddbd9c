"""ga-ablation (issue 17): is it the genetic algorithm's update-contribution fitness that helps?

``experiments/ga-ablation.toml``: GA-MADDPG's genome under four controllers on ``main``, the
paper's update-contribution fitness (Sections 3.4-3.5), a return fitness (PBT-style), the
frozen Table 1 genome (MADDPG itself) and random search.

Figure ``extra-ga-ablation`` (:func:`extra_ga_ablation`): the return of each controller over
training, with main-comparison's reference policies, and the critic learning rate each
controller chose. Claims (numbered after the paper's eight): 9 the update fitness ends above
the return fitness, 10 above the frozen genome (final evaluation returns, compared across
variants). Finding (:func:`frozen_genome_check`, a :class:`FrozenGenome`): whether the frozen
genome's runs equal main-comparison's MADDPG runs of their seeds bit for bit, as they should;
:func:`frozen_sentence` writes it in the section "Beyond the paper".
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ugvbench.algos.registry import ALGORITHMS
from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.evidence.verify import compare_rows
from ugvbench.experiment.store import LABELS
from ugvbench.report.claims import CheckResult, Claim, Part, above, fmt_interval
from ugvbench.report.document import Block, Paragraph
from ugvbench.report.drawing import (
    GA_BINS,
    METRIC_LABELS,
    REFERENCE_STYLES,
    Drawing,
    FigureEntry,
    MissingData,
    band_text,
    curves,
    draw_band,
    gene_bins,
    need,
    reference_levels,
)
from ugvbench.report.scores import final_scores, intervals, window_scores
from ugvbench.report.style import SERIES, method_colour, method_label, new_figure, style_context

__all__ = [
    "ABLATION",
    "CLAIMS",
    "CONTROLLERS",
    "EXTRAS",
    "FrozenGenome",
    "blocks",
    "extra_ga_ablation",
    "frozen_genome_check",
    "frozen_sentence",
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
CLAIMS: list[Claim] = [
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
]


# --- the frozen genome is MADDPG ---------------------------------------------------------------
@dataclass(frozen=True)
class FrozenGenome:
    """The ablation's frozen-genome runs against main-comparison's MADDPG runs of their seeds:
    the seeds compared, and those where the two are not one run bit for bit (a defect)."""

    seeds: tuple[int, ...]
    differ: tuple[int, ...]

    @property
    def equal(self) -> bool:
        """Whether every pair compared is one run bit for bit."""
        return not self.differ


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


def frozen_genome_check(results: Results) -> FrozenGenome | None:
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
    return FrozenGenome(tuple(pairs), tuple(differ))


def frozen_sentence(found: FrozenGenome) -> str:
    """The section's sentence on the frozen genome."""
    seeds = ", ".join(str(s) for s in found.seeds)
    if found.equal:
        return (
            f"The frozen genome is MADDPG: its runs at seeds {seeds} equal main-comparison's "
            "MADDPG runs of those seeds bit for bit (evaluations and final paths in every "
            "column, the policies' files by sha256)."
        )
    return (
        f"The frozen genome differs from MADDPG at seeds {', '.join(map(str, found.differ))} "
        f"(of seeds {seeds} compared): its runs should equal main-comparison's MADDPG runs of "
        "those seeds bit for bit (docs/algorithms.md, GA-MADDPG); a defect to report."
    )


def blocks(found: FrozenGenome) -> list[Block]:
    """The frozen genome's sentence."""
    return [Paragraph(frozen_sentence(found))]


#: The ablation's figure (beyond the paper).
EXTRAS = [FigureEntry("extra-ga-ablation", "GA-MADDPG's fitness ablation", extra_ga_ablation)]
