"""mobile-vs-fixed-bs: does the mobile BS help? GA-MADDPG with the mobile BS and with the BS
fixed at its start.

Figure: Fig. 11 (GA-MADDPG's communication return over training, mobile versus fixed BS).
Claim (SPEC section 10): 7 the mobile BS gives the higher comm return from the start (in the
first and in the last tenth of training).
"""

from __future__ import annotations

from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.claims import CheckResult, Claim, Part, above, fmt_interval, needs
from ugvbench.report.drawing import (
    METRIC_LABELS,
    Drawing,
    FigureEntry,
    MissingData,
    band_text,
    curves,
    draw_band,
    need,
)
from ugvbench.report.scores import intervals, window_scores
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = ["CLAIMS", "FIGURES", "MOBILE", "fig11_mobile_vs_fixed"]

MOBILE = "mobile-vs-fixed-bs"


def fig11_mobile_vs_fixed(results: Results) -> Drawing:
    """Fig. 11: GA-MADDPG's communication return with the mobile versus the fixed BS."""
    res = need(results, MOBILE)
    variants = [v for v in res.expected_variants if v in set(res.episodes.scenario)]
    cs = curves(res.episodes, "scenario", variants, "episode", "comm_return")
    if not cs:
        raise MissingData("mobile-vs-fixed-bs: no training episodes")
    with style_context():
        fig = new_figure(figsize=(5.2, 3.2), layout="constrained")
        ax = fig.subplots()
        for k, c in enumerate(cs):
            draw_band(ax, c, method_colour(c.label, k), method_label(c.label))
        ax.set_xlabel("episode")
        ax.set_ylabel(METRIC_LABELS["comm_return"])
        ax.set_title("GA-MADDPG: mobile versus fixed BS")
        ax.grid(alpha=0.3, lw=0.5)
        ax.legend()
    caption = (
        "Fig. 11 analogue: GA-MADDPG's communication return with the mobile BS and with the "
        f"BS fixed at its start, at the {res.scale} scale. " + band_text(cs, "episodes")
    )
    return Drawing(fig, caption)


def _claim7(res: ExperimentResults) -> CheckResult:
    ep = res.episodes[res.episodes.algorithm == "ga-maddpg"]
    variants = ["mobile-bs", "fixed-bs"]
    missing = needs(list(ep.scenario.unique()), variants)
    parts, numbers = [], []
    for where, what in (("first", "in the first tenth"), ("last", "in the last tenth")):
        ivs = intervals(window_scores(ep, "comm_return", where), by="scenario")
        if all(v in ivs for v in variants):
            a, b = ivs["mobile-bs"], ivs["fixed-bs"]
            parts.append(
                Part(
                    f"mobile above fixed {what}",
                    above(a, b),
                    f"{fmt_interval(a)} vs {fmt_interval(b)}",
                )
            )
            numbers.append(f"{what}: mobile {fmt_interval(a)}, fixed {fmt_interval(b)}")
    counts = ep.groupby("scenario", observed=True)["run_id"].nunique()
    seeds = {f"ga-maddpg ({v})": int(counts[v]) for v in variants if v in counts}
    return parts, "; ".join(numbers) or "missing", [f"variant {v}" for v in missing], seeds


CLAIMS: list[Claim] = [
    Claim(
        7,
        MOBILE,
        "The mobile BS gives a higher comm return than the fixed BS from the start (Fig. 11)",
        _claim7,
    ),
]


#: The paper's figure of the mobile BS.
FIGURES = [
    FigureEntry(
        "fig11-mobile-vs-fixed-bs", "Fig. 11: mobile versus fixed BS", fig11_mobile_vs_fixed
    ),
]
